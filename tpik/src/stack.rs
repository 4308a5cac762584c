//! The priority stack: levels applied in order to `(rho, Q)`, then the minimum-velocity level.

use nalgebra::allocator::Allocator;
use nalgebra::{
    Const, DMatrix, DefaultAllocator, Dim, DimDiff, DimName, DimSub, Matrix, OMatrix, OVector,
    SMatrix, SVector, Storage, Vector, U1,
};

use crate::pinv::{coupled_rows, low_rank_factor, regularized_pinv_sym, regularized_solve_sym};
use crate::SolverParams;

/// iCAT task-priority solver over `D` control variables.
///
/// Start with [`Stack::new`] (or [`Stack::reset`] to reuse it every tick), [`Stack::apply`]
/// each level in priority order, then [`Stack::finish`] for `ydot`.
///
/// One level `(A, J, xdot)` does, with `X = J Q`, `P1 = X#(A, Q)`, `P2 = X#(A, I)`, `W = X P1`:
/// `rho' = (I - Q P2 W J) rho + Q P2 W xdot` and `Q' = Q (I - P2 X)`. The products are
/// formed in the `D x D` space, row by row, so a level of any height costs no allocation:
/// with `G = X^T A^2 X` and `g = X^T A^2 (J rho - xdot)`, `Q P2 W J rho - Q P2 W xdot =
/// Q R2 G R1 g` and `Q P2 X = Q R2 G`, where `R1`, `R2` are the regularized inverses of
/// `X^T A^2 X + X^T (I - A) A X (+ eta (I - Q)^T (I - Q) for R1)`.
#[derive(Clone, Debug)]
pub struct Stack<D: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    params: SolverParams,
    rho: OVector<f64, D>,
    q: OMatrix<f64, D, D>,
    q_is_identity: bool,
    gram: OMatrix<f64, D, D>,
    weighted: OMatrix<f64, D, D>,
    g: OVector<f64, D>,
    /// `(I - Q)^T (I - Q)`, kept up to date with `Q`.
    ctc: OMatrix<f64, D, D>,
}

/// What one level did, for `tandem solve --explain`.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelReport {
    /// Singular values of `A J Q` above the regularization threshold.
    pub effective_rank: usize,
    /// Dimension of the control space left to lower levels before this level.
    pub free_before: usize,
    /// Dimension of the control space left to lower levels after this level.
    pub free_after: usize,
    /// Whether the level had any non-zero activation (an all-zero level is skipped).
    pub applied: bool,
}

impl<D> Stack<D>
where
    D: Dim + DimSub<U1>,
    DefaultAllocator: Allocator<D, D> + Allocator<D> + Allocator<DimDiff<D, U1>>,
{
    /// A stack of compile-time size (`Const<N>`).
    pub fn new(params: SolverParams) -> Self
    where
        D: DimName,
    {
        Self::with_dim(D::name(), params)
    }

    /// A stack of `dim` control variables (`Dyn(n)` for run-time sizes).
    pub fn with_dim(dim: D, params: SolverParams) -> Self {
        Self {
            params,
            rho: OVector::zeros_generic(dim, U1),
            q: OMatrix::identity_generic(dim, dim),
            q_is_identity: true,
            gram: OMatrix::zeros_generic(dim, dim),
            weighted: OMatrix::zeros_generic(dim, dim),
            g: OVector::zeros_generic(dim, U1),
            ctc: OMatrix::zeros_generic(dim, dim),
        }
    }

    /// Back to `rho = 0`, `Q = I`, ready for the next solve.
    pub fn reset(&mut self) {
        self.rho.fill(0.0);
        self.q.fill_with_identity();
        self.q_is_identity = true;
        self.ctc.fill(0.0);
    }

    /// The solver parameters.
    pub fn params(&self) -> &SolverParams {
        &self.params
    }

    /// The velocity so far.
    pub fn rho(&self) -> &OVector<f64, D> {
        &self.rho
    }

    /// The projector `Q` so far: what is left to lower levels.
    pub fn projector(&self) -> &OMatrix<f64, D, D> {
        &self.q
    }

    /// Applies one level: `activation` is the diagonal of `A`, `jacobian` has one row per
    /// task row, `reference` is `xdot`. Returns false (and changes nothing) when every
    /// activation is zero, which is exact.
    ///
    /// # Panics
    /// When the sizes disagree (validate untrusted input before, see `tandem solve`).
    pub fn apply<R, SA, SJ, SX>(
        &mut self,
        activation: &Vector<f64, R, SA>,
        jacobian: &Matrix<f64, R, D, SJ>,
        reference: &Vector<f64, R, SX>,
    ) -> bool
    where
        R: Dim,
        SA: Storage<f64, R>,
        SJ: Storage<f64, R, D>,
        SX: Storage<f64, R>,
        DefaultAllocator: Allocator<R, D> + Allocator<R, R> + Allocator<R> + Allocator<D, R>,
    {
        let rows = jacobian.nrows();
        assert_eq!(
            activation.len(),
            rows,
            "activation length must equal Jacobian rows"
        );
        assert_eq!(
            reference.len(),
            rows,
            "reference length must equal Jacobian rows"
        );
        assert_eq!(
            jacobian.ncols(),
            self.rho.len(),
            "Jacobian columns must equal the stack size"
        );
        if activation.iter().all(|&a| a == 0.0) {
            return false;
        }
        let n = self.rho.len();
        // X = J Q, and each row's current error e = J rho - xdot.
        let x = jacobian * &self.q;
        let mut e = jacobian * &self.rho;
        e -= reference;
        // W = A^T A + (I - A) A weights the Gram of the pseudo-inverses; A^2 weights G and g.
        let mut xa = x.clone();
        let mut b = x.clone();
        let mut real_roots = true;
        for i in 0..rows {
            let a = activation[i];
            let w = a * a + (1.0 - a) * a;
            real_roots &= w >= 0.0;
            xa.row_mut(i).scale_mut(a * a);
            b.row_mut(i).scale_mut(w.max(0.0).sqrt());
        }
        x.tr_mul_to(&xa, &mut self.gram);
        xa.tr_mul_to(&e, &mut self.g);
        if real_roots {
            b.tr_mul_to(&b, &mut self.weighted); // B = W^(1/2) X
        } else {
            // An activation outside [0, 1] gives a negative weight: X^T (W X).
            let mut xw = x.clone();
            for i in 0..rows {
                let a = activation[i];
                xw.row_mut(i).scale_mut(a * a + (1.0 - a) * a);
            }
            x.tr_mul_to(&xw, &mut self.weighted);
        }
        // A level of fewer rows than control variables has a low-rank Gram: its regularized
        // inverse comes from the small rows x rows problem, exactly. The small problem pays
        // when it needs no damping (a Cholesky factor, while the rank-deficient n x n Gram
        // always needs an eigen-decomposition), or when its eigen-decomposition is the
        // fixed-size one (crate::eigen) on fewer rows than the coupled part of the n x n
        // Gram (a joint-limit level's Gram is diagonal: nothing to decompose), or small: at
        // most half as many rows as columns.
        if real_roots && rows < n {
            let eigen =
                2 * rows <= n || (rows <= crate::eigen::MAX && rows < coupled_rows(&self.weighted));
            if let Some(factor) = low_rank_factor(&b, &self.params, eigen) {
                self.update_low_rank(&factor);
                return true;
            }
        }
        let r2 = regularized_pinv_sym(self.weighted.clone(), &self.params);
        self.update(r2);
        true
    }

    /// Applies the minimum-velocity level (`A = I`, `J = I`, `xdot = 0`) and returns `ydot`.
    ///
    /// Only `rho` is updated: the projector this level would leave is never used (the next
    /// solve starts from [`Stack::reset`]), so [`Stack::projector`] stays the one before it.
    pub fn finish(&mut self) -> OVector<f64, D> {
        self.q.tr_mul_to(&self.q, &mut self.gram);
        self.weighted.copy_from(&self.gram);
        self.q.tr_mul_to(&self.rho, &mut self.g);
        // rho -= Q R2 G R1 g, with R2 only ever applied to one vector: never formed.
        let t = if self.q_is_identity {
            regularized_solve_sym(self.weighted.clone(), &self.g, &self.params)
        } else {
            self.r1_times_g()
        };
        let t = &self.gram * t;
        let t = regularized_solve_sym(self.weighted.clone(), &t, &self.params);
        self.rho.gemv(-1.0, &self.q, &t, 1.0);
        self.rho.clone()
    }

    /// `R1 g`, with `R1` the regularized inverse of `weighted + eta (I - Q)^T (I - Q)`.
    fn r1_times_g(&self) -> OVector<f64, D> {
        let mut m1 = self.weighted.clone();
        m1.zip_apply(&self.ctc, |m, c| *m += self.params.eta * c);
        regularized_solve_sym(m1, &self.g, &self.params)
    }

    /// `rho -= Q R2 G R1 g`, `Q -= Q R2 G`, from `R2` (the regularized inverse of the
    /// weighted Gram), the accumulated `G` and `g`.
    fn update(&mut self, r2: OMatrix<f64, D, D>) {
        let t = if self.q_is_identity {
            &r2 * &self.g
        } else {
            self.r1_times_g()
        };
        let t = &r2 * (&self.gram * t);
        let r2g = r2 * &self.gram;
        if self.q_is_identity {
            // Q = I: the products with Q are exact copies, skipped.
            self.rho -= t;
            self.q -= r2g;
        } else {
            self.rho.gemv(-1.0, &self.q, &t, 1.0);
            let delta = &self.q * r2g;
            self.q -= delta;
        }
        self.q_is_identity = false;
        let (n, _) = self.q.shape_generic();
        let mut c = OMatrix::<f64, D, D>::identity_generic(n, n);
        c -= &self.q;
        self.ctc.gemm_tr(1.0, &c, &c, 0.0);
    }

    /// [`Self::update`] for `R2 = F F^T` with `F` of `m < n` columns: every product is
    /// `O(m n^2)` and `(I - Q)^T (I - Q)` is updated rather than formed again.
    fn update_low_rank<R: Dim>(&mut self, f: &OMatrix<f64, D, R>)
    where
        DefaultAllocator: Allocator<D, R> + Allocator<R, R> + Allocator<R> + Allocator<R, D>,
    {
        let t = if self.q_is_identity {
            f * f.tr_mul(&self.g)
        } else {
            self.r1_times_g()
        };
        let t = &self.gram * t;
        let t = f * f.tr_mul(&t);
        self.rho.gemv(-1.0, &self.q, &t, 1.0);
        // delta = Q R2 G = U V^T with U = Q F, V = G F (G is symmetric).
        let u = &self.q * f;
        let v = &self.gram * f;
        // C' = C + delta for C = I - Q: C'^T C' = C^T C + C^T delta + delta^T C + delta^T delta.
        let mut ctu = u.clone();
        ctu.gemm_tr(-1.0, &self.q, &u, 1.0);
        let cross = &ctu * v.transpose();
        self.ctc += &cross;
        self.ctc.gemm_tr(1.0, &v.transpose(), &ctu.transpose(), 1.0);
        let utu = u.tr_mul(&u);
        let vu = &v * utu;
        self.ctc.gemm(1.0, &vu, &v.transpose(), 1.0);
        self.q.gemm(-1.0, &u, &v.transpose(), 1.0);
        self.q_is_identity = false;
    }

    /// Explains a level before it is applied: its effective rank and the free dimensions
    /// around it. Allocates; meant for diagnostics, not for the control loop.
    pub fn explain_level<R, SA, SJ>(
        &self,
        activation: &Vector<f64, R, SA>,
        jacobian: &Matrix<f64, R, D, SJ>,
    ) -> usize
    where
        R: Dim,
        SA: Storage<f64, R>,
        SJ: Storage<f64, R, D>,
    {
        let rows = jacobian.nrows();
        let n = self.rho.len();
        let mut ax = DMatrix::<f64>::zeros(rows, n);
        for i in 0..rows {
            for k in 0..n {
                let mut s = 0.0;
                for j in 0..n {
                    s += jacobian[(i, j)] * self.q[(j, k)];
                }
                ax[(i, k)] = activation[i] * s;
            }
        }
        ax.singular_values()
            .iter()
            .filter(|&&s| s > self.params.threshold)
            .count()
    }

    /// How much of the control space is still free for lower levels: `trace(Q)`, which is
    /// the number of free dimensions when `Q` is a projector and varies continuously with
    /// the activations in between.
    pub fn free_dimensions(&self) -> f64 {
        self.q.trace()
    }
}

/// A fixed-size stack for code that is generic over the number of control variables.
///
/// nalgebra's eigen-decomposition needs a concrete size, which generic code cannot name;
/// this trait is implemented for `Stack<Const<N>>`, `N` in `1..=16`, and carries it.
pub trait Solver<const N: usize> {
    /// A new stack.
    fn with_params(params: SolverParams) -> Self;
    /// See [`Stack::reset`].
    fn reset(&mut self);
    /// See [`Stack::apply`].
    fn level<const R: usize>(
        &mut self,
        activation: &SVector<f64, R>,
        jacobian: &SMatrix<f64, R, N>,
        reference: &SVector<f64, R>,
    ) -> bool;
    /// See [`Stack::finish`].
    fn finish(&mut self) -> SVector<f64, N>;
}

macro_rules! solver_sizes {
    ($($n:literal)*) => {$(
        impl Solver<$n> for Stack<Const<$n>> {
            fn with_params(params: SolverParams) -> Self {
                Stack::new(params)
            }
            fn reset(&mut self) {
                Stack::reset(self)
            }
            fn level<const R: usize>(
                &mut self,
                activation: &SVector<f64, R>,
                jacobian: &SMatrix<f64, R, $n>,
                reference: &SVector<f64, R>,
            ) -> bool {
                self.apply(activation, jacobian, reference)
            }
            fn finish(&mut self) -> SVector<f64, $n> {
                Stack::finish(self)
            }
        }
    )*};
}

solver_sizes!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
