//! Convergence-aware stopping of a registration stage: an option next to the paper's fixed
//! iteration count (which stays the default and the reference).
//!
//! A stage with a [`Convergence`] rule compares its state every `window` iterations with the
//! state `window` iterations earlier. At a check after iteration `t` (`t` a positive multiple
//! of `W = window`; `L_t` the total loss of iteration `t`, `P_t` the moving template before
//! that iteration's update, working units) it computes
//!
//! - the relative change of the loss, `r = |L_t − L_{t−W}| / |L_{t−W}|`, and
//! - the largest per-vertex offset change, `δ = maxᵢ ‖P_t,i − P_{t−W},i‖`; the template
//!   positions are fixed during a stage, so this is the change of the offsets `D`,
//!
//! and stops the stage when `r < rel_tol` and `δ < offset_tol`, once at least
//! `min_iterations` iterations have run. Only one earlier state is kept (the last check's),
//! so the rule costs one copy of the positions every `W` iterations.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::config::MAX_ITERATIONS;
use crate::error::{OptimError, Result};

/// When a stage may stop before its iteration budget (see the module docs for the test).
///
/// Tolerances are in the registration's working units (120 per FLAME metre, so an
/// `offset_tol` of 1e-3 is about 8 µm). The default, the same for both stages, was chosen
/// on a synthetic head ([`Convergence::default`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Convergence {
    /// Iterations between two checks, `W ≥ 1`.
    pub window: usize,
    /// The stage stops only if the loss changed by less than this fraction over the last
    /// window (0: never).
    pub rel_tol: f64,
    /// … and no vertex's offset moved by this much or more over the last window (working
    /// units; 0: never).
    pub offset_tol: f64,
    /// Never stop before this many iterations.
    pub min_iterations: usize,
}

impl Convergence {
    /// `window` within `1..=MAX_ITERATIONS`, `min_iterations ≤ MAX_ITERATIONS`, finite
    /// non-negative tolerances; the error names the field (`convergence.window`, …).
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_ITERATIONS).contains(&self.window) {
            return Err(OptimError::InvalidArgument(format!(
                "convergence.window must be within 1..={MAX_ITERATIONS}, got {}",
                self.window
            )));
        }
        if self.min_iterations > MAX_ITERATIONS {
            return Err(OptimError::InvalidArgument(format!(
                "convergence.min_iterations must be at most {MAX_ITERATIONS}, got {}",
                self.min_iterations
            )));
        }
        for (name, v) in [("rel_tol", self.rel_tol), ("offset_tol", self.offset_tol)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(OptimError::InvalidArgument(format!(
                    "convergence.{name} must be finite and non-negative, got {v}"
                )));
            }
        }
        Ok(())
    }
}

impl Default for Convergence {
    /// A 50-iteration window, 1e-3 relative loss change, 1e-2 working units (83 µm) of
    /// offset change, at least 200 iterations. On a synthetic head with the paper's
    /// settings (`docs/results.md`, "Registration schedules") stage 1 passes this near
    /// iteration 450 (its window changes fall to ~1e-4 and ~5e-3 and stay there), while
    /// stage 2, still improving at 1000 iterations, never does.
    fn default() -> Self {
        Convergence {
            window: 50,
            rel_tol: 1e-3,
            offset_tol: 1e-2,
            min_iterations: 200,
        }
    }
}

/// One comparison of a stage's state with the state a window earlier.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowCheck {
    /// The iteration checked (0-based; `iteration + 1` iterations have run).
    pub iteration: usize,
    /// `|L_t − L_{t−W}| / |L_{t−W}|`.
    pub rel_change: f64,
    /// `maxᵢ ‖P_t,i − P_{t−W},i‖`, working units.
    pub max_offset_change: f64,
    /// Whether this check stopped the stage.
    pub stop: bool,
}

/// Applies a [`Convergence`] rule to a stage's iterations as they come.
#[derive(Clone, Debug)]
pub struct ConvergenceMonitor {
    rule: Convergence,
    /// The loss and positions at the last check (or iteration 0).
    anchor: Option<(usize, f64, Vec<Vec3>)>,
    checks: Vec<WindowCheck>,
}

impl ConvergenceMonitor {
    /// A monitor of `rule`, which must be valid ([`Convergence::validate`]).
    pub fn new(rule: &Convergence) -> Result<Self> {
        rule.validate()?;
        Ok(ConvergenceMonitor {
            rule: rule.clone(),
            anchor: None,
            checks: Vec::new(),
        })
    }

    /// Feed iteration `iteration` (0, 1, 2, … in order): its total `loss` and the moving
    /// template's `positions` before its update. Returns whether the stage should stop
    /// after it. Positions are copied only at checks.
    pub fn observe(&mut self, iteration: usize, loss: f64, positions: &[Vec3]) -> bool {
        let w = self.rule.window;
        let Some((start, old_loss, old)) = &mut self.anchor else {
            self.anchor = Some((iteration, loss, positions.to_vec()));
            return false;
        };
        if iteration < *start + w {
            return false;
        }
        let rel_change = (loss - *old_loss).abs() / old_loss.abs().max(f64::MIN_POSITIVE);
        let max_offset_change = old
            .iter()
            .zip(positions)
            .map(|(a, b)| a.distance(*b) as f64)
            .fold(0.0, f64::max);
        // Positions of another length cannot be compared: never converged.
        let comparable = old.len() == positions.len();
        let stop = comparable
            && iteration + 1 >= self.rule.min_iterations
            && rel_change < self.rule.rel_tol
            && max_offset_change < self.rule.offset_tol;
        self.checks.push(WindowCheck {
            iteration,
            rel_change,
            max_offset_change,
            stop,
        });
        *start = iteration;
        *old_loss = loss;
        old.clear();
        old.extend_from_slice(positions);
        stop
    }

    /// Every check so far, in order.
    pub fn checks(&self) -> &[WindowCheck] {
        &self.checks
    }

    /// The rule applied.
    pub fn rule(&self) -> &Convergence {
        &self.rule
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(window: usize, min_iterations: usize) -> Convergence {
        Convergence {
            window,
            rel_tol: 1e-3,
            offset_tol: 0.05,
            min_iterations,
        }
    }

    /// Feed `loss(t)` and `positions(t)` for `n` iterations; the iteration after which the
    /// monitor stops, if it does.
    fn run(
        rule: &Convergence,
        n: usize,
        loss: impl Fn(usize) -> f64,
        positions: impl Fn(usize) -> Vec<Vec3>,
    ) -> (Option<usize>, ConvergenceMonitor) {
        let mut m = ConvergenceMonitor::new(rule).unwrap();
        for t in 0..n {
            if m.observe(t, loss(t), &positions(t)) {
                return (Some(t), m);
            }
        }
        (None, m)
    }

    fn still(_: usize) -> Vec<Vec3> {
        vec![Vec3::ZERO, Vec3::X]
    }

    #[test]
    fn a_settled_loss_stops_at_the_first_check_past_min_iterations() {
        // 1 + 2^-t: 2 → 1.001 over the first window, below 1e-3 relative change after.
        let (stop, m) = run(&rule(10, 25), 100, |t| 1.0 + 0.5f64.powi(t as i32), still);
        // The check at 10 sees the loss still falling; the one at 20 comes too early
        // (21 < 25 iterations run); 30 stops.
        assert_eq!(stop, Some(30));
        let its: Vec<usize> = m.checks().iter().map(|c| c.iteration).collect();
        assert_eq!(its, [10, 20, 30]);
        assert!(m.checks()[0].rel_change > 0.4);
        assert!(m.checks()[1..].iter().all(|c| c.rel_change < 1e-3));
        assert_eq!(m.checks().iter().filter(|c| c.stop).count(), 1);
    }

    #[test]
    fn a_steadily_falling_loss_never_stops() {
        // 1 % less every iteration: ~10 % a window.
        let (stop, m) = run(&rule(10, 0), 200, |t| 0.99f64.powi(t as i32), still);
        assert_eq!(stop, None);
        assert_eq!(m.checks().len(), 19);
        for c in m.checks() {
            assert!(
                (c.rel_change - (1.0 - 0.99f64.powi(10))).abs() < 1e-9,
                "{c:?}"
            );
        }
    }

    #[test]
    fn a_moving_vertex_holds_the_stage_until_it_settles() {
        // Flat loss; vertex 1 moves 0.02 an iteration (0.2 a window) until iteration 45.
        let positions = |t: usize| vec![Vec3::ZERO, Vec3::X * 0.02 * t.min(45) as f32];
        let (stop, m) = run(&rule(10, 0), 200, |_| 2.0, positions);
        // The window 40..50 still holds 0.1 of motion (above the tolerance 0.05); 50..60
        // is still.
        assert_eq!(stop, Some(60));
        let moved: Vec<f64> = m.checks().iter().map(|c| c.max_offset_change).collect();
        assert_eq!(moved.len(), 6);
        for d in &moved[..4] {
            assert!((d - 0.2).abs() < 1e-6, "{moved:?}");
        }
        assert!((moved[4] - 0.1).abs() < 1e-6, "{moved:?}");
        assert_eq!(moved[5], 0.0);
    }

    #[test]
    fn zero_tolerances_never_stop_and_a_window_of_one_checks_every_iteration() {
        let r = Convergence {
            window: 1,
            rel_tol: 0.0,
            offset_tol: 0.0,
            min_iterations: 0,
        };
        let (stop, m) = run(&r, 30, |_| 1.0, still);
        assert_eq!(stop, None);
        assert_eq!(m.checks().len(), 29);
        let r = Convergence {
            rel_tol: 1e-6,
            offset_tol: 1e-6,
            ..r
        };
        assert_eq!(run(&r, 30, |_| 1.0, still).0, Some(1));
    }

    #[test]
    fn invalid_rules_are_refused_naming_the_field() {
        assert!(Convergence::default().validate().is_ok());
        type Spoil = fn(&mut Convergence);
        let bad: [(&str, Spoil); 5] = [
            ("convergence.window", |c| c.window = 0),
            ("convergence.window", |c| c.window = MAX_ITERATIONS + 1),
            ("convergence.rel_tol", |c| c.rel_tol = f64::NAN),
            ("convergence.offset_tol", |c| c.offset_tol = -1e-3),
            ("convergence.min_iterations", |c| {
                c.min_iterations = usize::MAX
            }),
        ];
        for (field, spoil) in bad {
            let mut c = Convergence::default();
            spoil(&mut c);
            let e = c.validate().expect_err(field).to_string();
            assert!(e.contains(field), "{field}: {e}");
            assert!(ConvergenceMonitor::new(&c).is_err());
        }
    }
}
