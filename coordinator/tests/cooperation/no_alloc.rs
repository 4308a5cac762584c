//! The coordinator performs no heap allocation, for two arms or sixteen (a counting global
//! allocator watches).

use tandem_testkit::allocations_in;

use nalgebra::{Isometry3, SMatrix, Translation3, UnitQuaternion, Vector3};
use tandem_coordinator::{
    cooperate, cooperate_pair, object_projector, ArmRequest, CoordinatorParams, Twist,
};

fn request(k: usize) -> ArmRequest {
    let mut j =
        SMatrix::<f64, 6, 7>::from_fn(|r, c| (((r * 7 + c + 13 * k) as f64).powi(2) * 0.37).sin());
    // Rank 5, so that the constraint SVD has a zero singular value to skip.
    let row = j.row(0) * 0.4 - j.row(2) * 0.7;
    j.set_row(5, &row);
    ArmRequest {
        xdot_nc: Twist::from_fn(|r, _| (r + k) as f64 * 0.1),
        xref: Twist::from_fn(|r, _| (r * k) as f64 * 0.05),
        h: object_projector(&j),
        implied_object: Isometry3::from_parts(
            Translation3::new(0.001 * k as f64, 0.0, 0.0),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.01 * k as f64)),
        ),
    }
}

#[test]
fn the_counter_sees_allocations() {
    // Guards against a counter that never counts, which would make the tests below vacuous.
    let n = allocations_in(|| {
        std::hint::black_box(vec![1.0_f64; 16]);
    });
    assert!(n >= 1);
}

#[test]
fn cooperate_pair_does_not_allocate() {
    let (a, b) = (request(1), request(2));
    let params = CoordinatorParams {
        stress_gain: 2.0,
        ..CoordinatorParams::default()
    };
    let mut sum = 0.0;
    let n = allocations_in(|| {
        for k in 0..100 {
            let mut a = a;
            a.xdot_nc[0] += k as f64 * 1e-3;
            let coop = cooperate_pair(std::hint::black_box(&params), &a, &b);
            sum += coop.xtilde[0].sum() + coop.xtilde[1].sum();
        }
    });
    assert!(sum.is_finite());
    assert_eq!(n, 0, "cooperate_pair allocated {n} times");
}

#[test]
fn two_arm_cooperate_and_projector_do_not_allocate() {
    let arms = [request(3), request(4)];
    let params = CoordinatorParams::default();
    let j = SMatrix::<f64, 6, 7>::from_fn(|r, c| (((r + 2 * c) as f64).powi(2) * 0.21).cos());
    let mut w = [0.0; 2];
    let mut xt = [Twist::zeros(); 2];
    let mut sum = 0.0;
    let n = allocations_in(|| {
        for _ in 0..100 {
            sum += cooperate(&params, std::hint::black_box(&arms), &mut w, &mut xt).sum();
            sum += object_projector(std::hint::black_box(&j)).trace();
        }
    });
    assert!(sum.is_finite());
    assert_eq!(n, 0, "two-arm path allocated {n} times");
}

#[test]
fn n_arm_cooperate_and_step_do_not_allocate() {
    use tandem_coordinator::Coordinator;
    use tandem_messages::CoopRequest;

    let arms: Vec<ArmRequest> = (0..16).map(|k| request(k + 1)).collect();
    let params = CoordinatorParams {
        stress_gain: 1.0,
        ..CoordinatorParams::default()
    };
    let coordinator = Coordinator::new(params, (0..8).collect());
    let requests: Vec<CoopRequest> = arms[..8]
        .iter()
        .enumerate()
        .map(|(r, a)| {
            let mut q = CoopRequest::default();
            q.header.tick = 7;
            q.robot = r as u32;
            q.xdot_nc = a.xdot_nc.into();
            q.xref = a.xref.into();
            q.h = std::array::from_fn(|i| std::array::from_fn(|j| a.h[(i, j)]));
            q.object_orientation = [0.0, 0.0, 0.0, 1.0];
            q
        })
        .collect();
    let mut w = [0.0; 16];
    let mut xt = [Twist::zeros(); 16];
    let mut sum = 0.0;
    let n = allocations_in(|| {
        for n in [3, 8, 16] {
            sum += cooperate(
                &params,
                std::hint::black_box(&arms[..n]),
                &mut w[..n],
                &mut xt[..n],
            )
            .sum();
        }
        let out = coordinator.step(7, std::hint::black_box(&requests));
        assert_eq!(out.valid, 1);
        sum += out.xhat.iter().sum::<f64>();
    });
    assert!(sum.is_finite());
    assert_eq!(n, 0, "the N-arm path allocated {n} times");
}

#[test]
fn the_coordinator_process_answers_and_sequences_without_allocating() {
    use tandem_coordinator::CoordinatorNode;
    use tandem_messages::{ControllerStatus, CoopRequest};
    use tandem_runtime::{MemoryIo, Mode, Msg, Process, Woken};

    let mission = tandem_testkit::mission("cooperative");
    for mode in [Mode::Lockstep, Mode::Realtime] {
        let mut node = CoordinatorNode::new(&mission, mode);
        let mut io = MemoryIo::at(0);
        node.start(&mut io).unwrap();
        // Room for everything sent and refreshed: the in-memory ports do not allocate either.
        io.sent.reserve(10_000);
        io.refreshed.reserve(100);
        let mut tick = |k: u64, io: &mut MemoryIo| {
            for robot in 0..2 {
                let mut r = CoopRequest {
                    robot,
                    ..CoopRequest::default()
                };
                for i in 0..6 {
                    r.h[i][i] = 1.0;
                }
                r.xdot_nc[3] = 0.01 * robot as f64;
                r.header.tick = k;
                node.input(Msg::Request(&r), io).unwrap();
                let mut s = ControllerStatus {
                    controller: robot,
                    ..ControllerStatus::default()
                };
                s.header.tick = k;
                node.input(Msg::Status(&s), io).unwrap();
            }
            let woken = Woken {
                by_event: true,
                at_ns: k * 1_000_000,
                received: 4,
            };
            node.wake(woken, io).unwrap();
        };
        for k in 1..5 {
            tick(k, &mut io);
        }
        let sent = io.sent.len();
        let mut per_tick = Vec::with_capacity(100);
        for k in 5..105 {
            per_tick.push((k, allocations_in(|| tick(k, &mut io))));
        }
        per_tick.retain(|(_, n)| *n > 0);
        // An answer and a phase per tick.
        assert_eq!(io.sent.len() - sent, 200, "{mode:?}");
        assert_eq!(per_tick, [], "{mode:?}: (tick, allocations)");
    }
}
