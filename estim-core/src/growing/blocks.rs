//! Blocks in and out of a [`GrowingEkf`]: made from a reading by an
//! inverse model, pushed with an independent prior, removed.

use super::GrowingEkf;
use super::inverse::{InverseMeasurement, Inverted};
use crate::error::Error;
use crate::filter::check_measurement;
use crate::jacobian::measurement_jacobian;
use crate::linalg::{check_finite, check_result, congruence, congruence_plus};
use crate::model::Measurement;
use crate::space::{Cov, Joint, State};
use nalgebra::{Const, SMatrix};
use std::marker::PhantomData;

impl<F, B, const DF: usize, const DB: usize> GrowingEkf<F, B>
where
    F: State<Dim = Const<DF>>,
    B: State<Dim = Const<DB>>,
{
    /// Adds a block from a reading `z` of it: `b = g(f, z)` by `sensor`'s
    /// inverse model, with `G_f = ∂g/∂f` and `G_z = ∂g/∂z` (analytic or
    /// derived), `P_bb = G_f P_ff G_fᵀ + G_z R G_zᵀ` and the cross terms
    /// `P_b· = G_f P_f·` (`R` the sensor's noise at `(f, b)`). Returns the
    /// new block's index. Cost `O(dim F · dim B · n)`.
    ///
    /// # Errors
    ///
    /// A non-finite `z`, `R`, block or Jacobian; an `R` with a negative
    /// variance. The filter is unchanged on error.
    pub fn augment<M, Z, const D: usize>(&mut self, sensor: &M, z: &Z) -> Result<usize, Error>
    where
        M: Measurement<Joint<F, B, D>, Output = Z> + InverseMeasurement<F, B, Reading = Z>,
        Z: State<Dim = Const<DB>>,
    {
        let (b, pbb, gf) = self.new_block::<M, Z, D>(sensor, z)?;
        self.attach(b, &pbb, &gf)
    }

    /// Appends block `b` made with `G_f`: its covariance `pbb` and the
    /// cross terms `G_f P_f·`.
    pub(super) fn attach(
        &mut self,
        b: B,
        pbb: &SMatrix<f64, DB, DB>,
        gf: &SMatrix<f64, DB, DF>,
    ) -> Result<usize, Error> {
        // row a of the new block against every old direction j: Σ_k G_f[a, k] P[k, j]
        let n = self.dim();
        self.work.clear();
        self.work.resize((DB + 1) * n, 0.0);
        let (cross, column) = self.work.split_at_mut(DB * n);
        for kk in 0..DF {
            self.p.column_into(kk, column);
            for a in 0..DB {
                let gak = gf[(a, kk)];
                for (o, p) in cross[a * n..(a + 1) * n].iter_mut().zip(column.iter()) {
                    *o += gak * p;
                }
            }
        }
        check_finite("new block cross covariance", cross)?;
        self.append(b, pbb);
        for a in 0..DB {
            for j in 0..n {
                self.p.set(n + a, j, self.work[a * n + j]);
            }
        }
        Ok(self.blocks.len() - 1)
    }

    /// Checks that [`augment`](Self::augment) would make a block of reading
    /// `z`, without changing anything: the new block, its Jacobians and its
    /// covariance finite, `R` a noise covariance (the cross terms are then
    /// finite unless they overflow). Cost `O(D²)`.
    ///
    /// # Errors
    ///
    /// Those of [`augment`](Self::augment) but an overflow of the cross terms.
    pub fn check_augment<M, Z, const D: usize>(&self, sensor: &M, z: &Z) -> Result<(), Error>
    where
        M: Measurement<Joint<F, B, D>, Output = Z> + InverseMeasurement<F, B, Reading = Z>,
        Z: State<Dim = Const<DB>>,
    {
        self.new_block::<M, Z, D>(sensor, z).map(|_| ())
    }

    /// The block a reading makes, its covariance and `G_f`, checked.
    #[allow(clippy::type_complexity)]
    pub(super) fn new_block<M, Z, const D: usize>(
        &self,
        sensor: &M,
        z: &Z,
    ) -> Result<(B, SMatrix<f64, DB, DB>, SMatrix<f64, DB, DF>), Error>
    where
        M: Measurement<Joint<F, B, D>, Output = Z> + InverseMeasurement<F, B, Reading = Z>,
        Z: State<Dim = Const<DB>>,
    {
        if !z.is_finite() {
            return Err(Error::NonFinite { what: "measurement z" });
        }
        let at = Joint::<F, Z, D>::new(self.fixed.clone(), z.clone());
        let (mut b, g) =
            measurement_jacobian::<Joint<F, Z, D>, Inverted<M, B>, D, DB>(&Inverted(sensor, PhantomData), &at);
        b.normalize();
        if !b.is_finite() {
            return Err(Error::NonFinite { what: "new block g(x, z)" });
        }
        check_finite("inverse measurement Jacobian G", g.as_slice())?;
        let r = sensor.noise(&Joint::new(self.fixed.clone(), b.clone()));
        check_measurement(z, &r)?;
        let gf = g.fixed_columns::<DF>(0).into_owned();
        let gz = g.fixed_columns::<DB>(DF).into_owned();
        let pbb = congruence_plus(&gf, &self.fixed_covariance(), Some(&congruence(&gz, &r)));
        check_result("new block covariance", &pbb)?;
        Ok((b, pbb, gf))
    }

    /// Adds block `b` with covariance `p`, uncorrelated with everything
    /// else (a landmark whose position is known independently). Returns its
    /// index. Cost `O(n)` amortised.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `b`; those of
    /// [`check_covariance`](crate::check_covariance) (semi-definite allowed)
    /// for `p`. The filter is unchanged on error.
    pub fn push(&mut self, b: B, p: Cov<B>) -> Result<usize, Error> {
        if !b.is_finite() {
            return Err(Error::NonFinite { what: "new block" });
        }
        crate::linalg::check_covariance("new block covariance", &p, true)?;
        self.append(b, &p);
        Ok(self.blocks.len() - 1)
    }

    /// Appends `b` with covariance `p`, its cross terms zero.
    fn append(&mut self, b: B, p: &SMatrix<f64, DB, DB>) {
        let n = self.dim();
        self.p.grow(DB);
        for j in 0..DB {
            for i in j..DB {
                self.p.set(n + i, n + j, p[(i, j)]);
            }
        }
        self.blocks.push(b);
    }

    /// Removes block `index` and its rows and columns of the covariance;
    /// the last block takes its place (its index becomes `index`), as
    /// `Vec::swap_remove`. Returns the removed block. Cost `O(n)`.
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] past the end (the filter is unchanged).
    pub fn remove(&mut self, index: usize) -> Result<B, Error> {
        self.check_index(index)?;
        let last = self.blocks.len() - 1;
        if index != last {
            let (o, ol) = (self.offset(index), self.offset(last));
            for a in 0..DB {
                for j in (0..ol).filter(|j| !(o..o + DB).contains(j)) {
                    let v = self.p.get(ol + a, j);
                    self.p.set(o + a, j, v);
                }
                for b in 0..=a {
                    let v = self.p.get(ol + a, ol + b);
                    self.p.set(o + a, o + b, v);
                }
            }
        }
        self.p.shrink(DB);
        Ok(self.blocks.swap_remove(index))
    }
}
