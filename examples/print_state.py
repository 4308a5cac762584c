#!/usr/bin/env python3
"""Print the live plant state of a running tandem stack.

Usage:
    pip install 'iceoryx2==0.10.*'          # must match the Rust side's iceoryx2 0.10
    ./target/release/tandem launch configs/cooperative.toml --mode realtime --run-dir /tmp/pyrun &
    ./target/release/tandem join /tmp/pyrun -- python3 examples/print_state.py /tmp/pyrun
    ./target/release/tandem join /tmp/pyrun -- python3 examples/print_state.py /tmp/pyrun --every 0.5 --count 10

`tandem join` runs the reader in the run's namespace, where its shared memory is (a run
has its own /dev/shm unless launched with `--bus shared`; docs/ABI.md). The argument is
the run dir, or the path to its run.json.

Subscribes to `tandem/plant/state` (payload `tandem.PlantState.v5`, layout in docs/ABI.md)
in the run's iceoryx2 prefix/root, read from run.json, and prints the newest state every
`--every` seconds: tick, time, per-robot joint positions (and vehicle pose for a UVMS),
object grasp stress. Stops on Ctrl-C, after `--count` lines, or when the plant's
publisher is gone (end of run). Read-only: it never publishes.
"""

import argparse
import ctypes
import json
import pathlib
import sys
import time

import iceoryx2 as iox2

MAX_ROBOTS = 16
ARM_JOINTS = 7
F64 = ctypes.c_double


# ctypes mirrors of the #[repr(C)] payloads in messages/src/lib.rs (sizes checked below).
class Header(ctypes.Structure):
    _fields_ = [("tick", ctypes.c_uint64), ("seq", ctypes.c_uint64),
                ("epoch", ctypes.c_uint64), ("stamp_ns", ctypes.c_uint64)]

    @staticmethod
    def type_name() -> str:
        return "tandem.Header.v1"


class RobotState(ctypes.Structure):
    _fields_ = [("q", F64 * ARM_JOINTS), ("qdot", F64 * ARM_JOINTS),
                ("vehicle", F64 * 6), ("vehicle_velocity", F64 * 6),
                ("altitude", F64), ("held", ctypes.c_uint8),
                ("has_vehicle", ctypes.c_uint8), ("_pad", ctypes.c_uint8 * 6)]

    @staticmethod
    def type_name() -> str:
        return "tandem.RobotState.v1"


class ObjectState(ctypes.Structure):
    _fields_ = [("attached", ctypes.c_uint8), ("_pad", ctypes.c_uint8 * 7),
                ("position", F64 * 3), ("orientation", F64 * 4),
                ("stress_position_m", F64), ("stress_angle_rad", F64),
                ("grasp", (F64 * 7) * MAX_ROBOTS)]

    @staticmethod
    def type_name() -> str:
        return "tandem.ObjectState.v3"


class MissionPhase(ctypes.Structure):
    _fields_ = [("header", Header), ("action", ctypes.c_uint32), ("previous", ctypes.c_uint32),
                ("switch_tick", ctypes.c_uint64), ("completed", ctypes.c_uint8),
                ("grasped", ctypes.c_uint8), ("_pad", ctypes.c_uint8 * 6),
                ("action_start_ticks", ctypes.c_uint64 * 16)]


class GraspForce(ctypes.Structure):
    _fields_ = [("internal_n", F64), ("internal_nm", F64), ("max_internal_n", F64),
                ("max_internal_nm", F64), ("histogram_n", ctypes.c_uint32 * 256),
                ("histogram_nm", ctypes.c_uint32 * 256)]


class PhysicsState(ctypes.Structure):
    _fields_ = [("len", ctypes.c_uint32), ("spec", ctypes.c_uint32), ("values", F64 * 192)]


class PlantState(ctypes.Structure):
    _fields_ = [("header", Header), ("time_s", F64), ("robot_count", ctypes.c_uint32),
                ("_pad", ctypes.c_uint32),
                ("robots", RobotState * MAX_ROBOTS), ("object", ObjectState),
                ("max_joint_limit_violation_rad", F64),
                ("max_stress_position_m", F64), ("max_stress_angle_rad", F64),
                ("phase", MissionPhase), ("lateness_us", F64),
                ("command_latency_us", F64 * MAX_ROBOTS),
                ("command_tick", ctypes.c_uint64 * MAX_ROBOTS),
                ("stage_us", (F64 * 7) * MAX_ROBOTS),
                ("grasp_force", GraspForce), ("physics", PhysicsState)]

    # iceoryx2's Python binding (get_type_name) takes the payload type name from a
    # `type_name()` method; it must equal the Rust #[type_name] or open() fails with
    # IncompatibleTypes.
    @staticmethod
    def type_name() -> str:
        return "tandem.PlantState.v6"


for t, size in ((Header, 32), (RobotState, 224), (ObjectState, 976), (MissionPhase, 184),
                (GraspForce, 2080), (PhysicsState, 1544), (PlantState, 9600)):
    assert ctypes.sizeof(t) == size and ctypes.alignment(t) == 8, t.__name__


def fmt(values) -> str:
    return "[" + " ".join(f"{v:+.3f}" for v in values) + "]"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", type=pathlib.Path, help="run dir of `tandem launch` or its run.json")
    ap.add_argument("--every", type=float, default=1.0, help="seconds between lines (1.0)")
    ap.add_argument("--count", type=int, default=0, help="stop after N lines (0: no limit)")
    args = ap.parse_args()

    run_json = args.run / "run.json" if args.run.is_dir() else args.run
    run = json.loads(run_json.read_text())
    root = run["root"] if run["root"].endswith("/") else run["root"] + "/"
    if not pathlib.Path(root).is_dir():  # the stack removes it at the end of the run
        if run.get("namespace"):  # the run has its own /dev/shm: outside it, nothing is seen
            sys.exit(f"run {run['prefix']} has its own /dev/shm: start this reader with "
                     f"`tandem join {args.run} -- python3 {sys.argv[0]} ...`")
        sys.exit(f"run {run['prefix']} is not running ({root} is gone)")

    # Same config as the Rust side (messages/src/bus.rs, Run::config).
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(run["prefix"])
    config.global_cfg.root_path = iox2.Path.new(root)
    node = (iox2.NodeBuilder.new()
            .name(iox2.NodeName.new("print_state_py"))
            .config(config)
            # As on the Rust side: leave SIGINT/SIGTERM to the program (KeyboardInterrupt).
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc))

    # Opener values are minimum requirements; these equal what the stack creates.
    try:
        service = (node.service_builder(iox2.ServiceName.new("tandem/plant/state"))
                   .publish_subscribe(PlantState)
                   .max_publishers(8).max_subscribers(8).max_nodes(32)
                   .subscriber_max_buffer_size(128).history_size(1)
                   .enable_safe_overflow(True)
                   .open())
    except iox2.PublishSubscribeOpenError as e:
        sys.exit(f"cannot open tandem/plant/state in run {run['prefix']}: {e!r}")
    subscriber = service.subscriber_builder().create()
    print(f"attached to run {run['prefix']} ({run.get('mission', '?')})", flush=True)

    printed = 0
    next_print = 0.0
    last, shown = None, True  # newest state seen; whether it was printed
    try:
        while True:
            # Read the publisher count before draining, so no last sample is missed.
            plant_gone = service.dynamic_config.number_of_publishers == 0
            while (sample := subscriber.receive()) is not None:
                last, shown = PlantState.from_buffer_copy(sample.payload().contents), False
                sample.delete()  # hand the slot back to the publisher at once
            # The end of the run: the plant (the only publisher) is gone.
            end = last is not None and plant_gone
            if last is not None and not shown and (time.monotonic() >= next_print or end):
                print_state(last)
                shown, printed = True, printed + 1
                next_print = time.monotonic() + args.every
            if end:
                print("plant gone: run over", flush=True)
                return 0
            if args.count and printed >= args.count:
                return 0
            time.sleep(0.01)
    except KeyboardInterrupt:
        return 0


def print_state(s: PlantState) -> None:
    o = s.object
    print(f"tick {s.header.tick:6d}  t {s.time_s:7.3f} s  "
          f"object attached={o.attached} stress {o.stress_position_m * 1e3:.2f} mm "
          f"{o.stress_angle_rad * 1e3:.2f} mrad (max {s.max_stress_position_m * 1e3:.2f} mm)")
    for i in range(min(s.robot_count, MAX_ROBOTS)):
        r = s.robots[i]
        line = f"  robot {i}  q {fmt(r.q)}"
        if r.has_vehicle:
            line += f"  vehicle eta {fmt(r.vehicle)}  alt {r.altitude:.2f} m"
        print(line + ("  HELD" if r.held else ""), flush=True)


if __name__ == "__main__":
    sys.exit(main())
