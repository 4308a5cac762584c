//! The priority stack: levels applied in order to `(rho, Q)`, then the minimum-velocity level.

use nalgebra::allocator::Allocator;
use nalgebra::{
    DMatrix, DefaultAllocator, Dim, DimDiff, DimName, DimSub, Matrix, OMatrix, OVector, RawStorage,
    Vector, U1,
};

use crate::pinv::regularized_pinv_sym;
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
    x: OVector<f64, D>,
    gram: OMatrix<f64, D, D>,
    weighted: OMatrix<f64, D, D>,
    g: OVector<f64, D>,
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
            x: OVector::zeros_generic(dim, U1),
            gram: OMatrix::zeros_generic(dim, dim),
            weighted: OMatrix::zeros_generic(dim, dim),
            g: OVector::zeros_generic(dim, U1),
        }
    }

    /// Back to `rho = 0`, `Q = I`, ready for the next solve.
    pub fn reset(&mut self) {
        self.rho.fill(0.0);
        self.q.fill_with_identity();
        self.q_is_identity = true;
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
        SA: RawStorage<f64, R>,
        SJ: RawStorage<f64, R, D>,
        SX: RawStorage<f64, R>,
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
        self.gram.fill(0.0);
        self.weighted.fill(0.0);
        self.g.fill(0.0);
        for i in 0..rows {
            let a = activation[i];
            if a == 0.0 {
                continue;
            }
            // x = (J_i Q)^T, and the row's current error J_i rho - xdot_i.
            let mut err = -reference[i];
            for j in 0..n {
                err += jacobian[(i, j)] * self.rho[j];
            }
            for k in 0..n {
                let mut s = 0.0;
                for j in 0..n {
                    s += jacobian[(i, j)] * self.q[(j, k)];
                }
                self.x[k] = s;
            }
            let a2 = a * a;
            self.gram.ger(a2, &self.x, &self.x, 1.0);
            self.weighted.ger(a2 + (1.0 - a) * a, &self.x, &self.x, 1.0);
            self.g.axpy(a2 * err, &self.x, 1.0);
        }
        self.update();
        true
    }

    /// Applies the minimum-velocity level (`A = I`, `J = I`, `xdot = 0`) and returns `ydot`.
    pub fn finish(&mut self) -> OVector<f64, D> {
        self.q.tr_mul_to(&self.q, &mut self.gram);
        self.weighted.copy_from(&self.gram);
        self.q.tr_mul_to(&self.rho, &mut self.g);
        self.update();
        self.rho.clone()
    }

    /// `rho -= Q R2 G R1 g`, `Q -= Q R2 G`, from the accumulated `G`, weighted Gram and `g`.
    fn update(&mut self) {
        let r2 = regularized_pinv_sym(self.weighted.clone(), &self.params);
        let t = if self.q_is_identity {
            &r2 * &self.g
        } else {
            let (n, _) = self.q.shape_generic();
            let mut iq = OMatrix::<f64, D, D>::identity_generic(n, n);
            iq -= &self.q;
            let mut m1 = self.weighted.clone();
            m1.gemm_tr(self.params.eta, &iq, &iq, 1.0);
            let r1 = regularized_pinv_sym(m1, &self.params);
            &r1 * &self.g
        };
        let t = &self.gram * t;
        let t = &r2 * t;
        self.rho.gemv(-1.0, &self.q, &t, 1.0);
        let qr2g = &self.q * r2 * &self.gram;
        self.q -= qr2g;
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
        SA: RawStorage<f64, R>,
        SJ: RawStorage<f64, R, D>,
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
