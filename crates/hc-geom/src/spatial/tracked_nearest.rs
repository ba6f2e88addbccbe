//! Exact nearest neighbours across the iterations of an optimisation, where the queries
//! and the searched cloud both move a little per call: most answers are certified from a
//! snapshot instead of searched.

use glam::Vec3;
use rayon::prelude::*;

use super::point_index::PointIndex;
use crate::error::{GeomError, Result};

/// For each of `Q` queries its nearest point in a cloud of `N` points, call after call,
/// while both move.
///
/// The cloud is indexed at a snapshot `P_s` (rebuilt now and then); each query keeps its
/// own snapshot: its position `q_s`, its nearest snapshot point `c` and the distance `r₂`
/// to its *second* nearest. With `δ_q = ‖q − q_s‖` and `Δ = maxᵤ ‖p(u) − p_s(u)‖`, every
/// other point `u ≠ c` is, by the triangle inequality, at least `r₂ − δ_q − Δ` from `q`,
/// so when
///
/// ```text
/// ‖q − p(c)‖ < r₂ − δ_q − Δ
/// ```
///
/// `c` is still `q`'s nearest point and no search runs. Otherwise the query takes a new
/// snapshot (its 2 nearest points in the indexed `P_s`) and, when the certificate still
/// fails, scans every point of `P_s` within `‖q − p(c)‖ + Δ` at its current position: the
/// nearest point lies in that ball, so the answer stays exact. The cloud's index is
/// rebuilt when more than [`Self::rebuild_fraction`] of the last call's queries had to
/// take a snapshot (a large `Δ` has made the certificates weak).
///
/// The answers are those of [`PointIndex::nearest`] on the current cloud up to ties
/// (a tie never certifies; it is resolved by a search). Both sides are compared in `f32`
/// with a relative margin of `1e-5`, far above the rounding of the distances. The idea is
/// the "verlet list" of molecular dynamics (Verlet, Phys. Rev. 159, 1967), applied to
/// the first neighbour with the second one as the skin.
pub struct TrackedNearest {
    index: PointIndex,
    queries: Vec<QuerySnapshot>,
    rebuild: bool,
    rebuild_fraction: f32,
    stats: TrackingStats,
}

/// One query's snapshot: where it was, its nearest indexed point then and the distance to
/// its second nearest (`+∞` with a single point). `at` is NaN before the first snapshot.
#[derive(Clone, Copy, Debug)]
struct QuerySnapshot {
    at: Vec3,
    nearest: u32,
    second: f32,
}

impl QuerySnapshot {
    const NONE: QuerySnapshot = QuerySnapshot {
        at: Vec3::NAN,
        nearest: u32::MAX,
        second: f32::NAN,
    };
}

/// What [`TrackedNearest::nearest`] did over its calls.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TrackingStats {
    /// Calls answered.
    pub calls: usize,
    /// Answers certified without a search.
    pub certified: usize,
    /// Answers that searched (`calls · Q − certified`, non-finite queries included).
    pub searched: usize,
    /// Searches that took a new snapshot (a 2-nearest query).
    pub snapshots: usize,
    /// Searches that scanned the ball of candidates.
    pub ball_searches: usize,
    /// Index rebuilds (the first build included).
    pub rebuilds: usize,
}

/// `r + 1e-5 · |r| + MIN_POSITIVE`: a distance widened past the rounding of another f32
/// evaluation of it.
fn widen(r: f32) -> f32 {
    r + 1e-5 * r.abs() + f32::MIN_POSITIVE
}

impl TrackedNearest {
    /// Track `num_queries` queries against `points` (`[N]`, the cloud's first positions).
    /// Errors as [`PointIndex::build`].
    pub fn new(points: &[Vec3], num_queries: usize) -> Result<Self> {
        Ok(TrackedNearest {
            index: PointIndex::build(points)?,
            queries: vec![QuerySnapshot::NONE; num_queries],
            rebuild: false,
            rebuild_fraction: 0.1,
            stats: TrackingStats {
                rebuilds: 1,
                ..TrackingStats::default()
            },
        })
    }

    /// Rebuild the cloud's index when more than this fraction of a call's queries took a
    /// snapshot (default 0.25; `0`: after every call that searched, `1`: never, which
    /// stays exact but searches more as the cloud drifts).
    pub fn with_rebuild_fraction(mut self, fraction: f32) -> Self {
        self.rebuild_fraction = fraction.clamp(0.0, 1.0);
        self
    }

    /// `N`, the cloud's points.
    pub fn num_points(&self) -> usize {
        self.index.len()
    }

    /// `Q`, the tracked queries.
    pub fn num_queries(&self) -> usize {
        self.queries.len()
    }

    /// What the calls so far did.
    pub fn stats(&self) -> TrackingStats {
        self.stats
    }

    /// The index into `points` (`[N]`, the cloud's current positions, in its order) of each
    /// query's nearest point (`[Q]`); `u32::MAX` for a non-finite query. Errors when the
    /// lengths differ from the tracked ones or a rebuild meets a non-finite point.
    pub fn nearest(&mut self, points: &[Vec3], queries: &[Vec3]) -> Result<Vec<u32>> {
        if points.len() != self.index.len() || queries.len() != self.queries.len() {
            return Err(GeomError::ShapeMismatch(format!(
                "tracking {} queries against {} points, got {} queries and {} points",
                self.queries.len(),
                self.index.len(),
                queries.len(),
                points.len()
            )));
        }
        let mut drift = max_drift(points, self.index.points());
        if self.rebuild || !drift.is_finite() {
            self.index = PointIndex::build(points)?;
            self.queries.fill(QuerySnapshot::NONE);
            self.stats.rebuilds += 1;
            drift = 0.0;
        }
        let index = &self.index;
        let answers: Vec<(u32, Outcome)> = self
            .queries
            .par_iter_mut()
            .zip(queries.par_iter())
            .with_min_len(256)
            .map(|(snapshot, &q)| answer(index, points, drift, snapshot, q))
            .collect();
        let mut nearest = Vec::with_capacity(answers.len());
        let mut searched = 0;
        for (i, outcome) in answers {
            nearest.push(i);
            match outcome {
                Outcome::Certified => self.stats.certified += 1,
                Outcome::Searched { snapshot, ball } => {
                    searched += 1;
                    self.stats.snapshots += usize::from(snapshot);
                    self.stats.ball_searches += usize::from(ball);
                }
            }
        }
        self.stats.searched += searched;
        self.stats.calls += 1;
        self.rebuild =
            drift > 0.0 && searched as f32 > self.rebuild_fraction * queries.len() as f32;
        Ok(nearest)
    }
}

/// How one query was answered: certified, or searched (taking a new snapshot, scanning
/// the ball of candidates, or both).
enum Outcome {
    Certified,
    Searched { snapshot: bool, ball: bool },
}

/// `maxᵤ ‖a(u) − b(u)‖` (NaN when a coordinate is).
fn max_drift(a: &[Vec3], b: &[Vec3]) -> f32 {
    a.par_iter()
        .zip(b.par_iter())
        .with_min_len(4096)
        .map(|(x, y)| x.distance(*y))
        .reduce(
            || 0.0,
            |m, d| {
                if d.is_nan() || m.is_nan() {
                    f32::NAN
                } else {
                    m.max(d)
                }
            },
        )
}

/// Whether `nearest`, at `upper` from the query, is certainly its nearest point: every other
/// point is at least `second − moved − drift` away.
fn certified(upper: f32, second: f32, moved: f32, drift: f32) -> bool {
    widen(upper) < second - moved - drift - 1e-5 * second.abs()
}

/// One query's nearest point among `points` (the cloud now; `index` holds it `drift` ago),
/// updating its snapshot.
fn answer(
    index: &PointIndex,
    points: &[Vec3],
    drift: f32,
    snapshot: &mut QuerySnapshot,
    q: Vec3,
) -> (u32, Outcome) {
    if !q.is_finite() {
        *snapshot = QuerySnapshot::NONE;
        return (
            u32::MAX,
            Outcome::Searched {
                snapshot: false,
                ball: false,
            },
        );
    }
    let distance_now = |u: u32| points[u as usize].distance(q);
    let valid = (snapshot.nearest as usize) < points.len();
    let moved = snapshot.at.distance(q);
    if valid
        && certified(
            distance_now(snapshot.nearest),
            snapshot.second,
            moved,
            drift,
        )
    {
        return (snapshot.nearest, Outcome::Certified);
    }
    // A query that has not moved since its snapshot against this index would get the same
    // snapshot again: it goes straight to the ball.
    let took_snapshot = !valid || moved > 0.0;
    if took_snapshot {
        let two = index.knn(q, 2);
        *snapshot = QuerySnapshot {
            at: q,
            nearest: two[0].index,
            second: two.get(1).map_or(f32::INFINITY, |n| n.dist2.sqrt()),
        };
    }
    let upper = distance_now(snapshot.nearest);
    if took_snapshot && certified(upper, snapshot.second, 0.0, drift) {
        return (
            snapshot.nearest,
            Outcome::Searched {
                snapshot: true,
                ball: false,
            },
        );
    }
    let searched = Outcome::Searched {
        snapshot: took_snapshot,
        ball: true,
    };
    if drift == 0.0 {
        // The cloud is the indexed one: its own search settles a tie as a cold one would.
        return (index.nearest(q).index, searched);
    }
    // The nearest point now is within `upper` of q, so its snapshot within `upper + drift`.
    let radius = widen(upper + drift);
    let best = index
        .within(q, radius * radius)
        .into_iter()
        .chain(std::iter::once(snapshot.nearest))
        .map(|u| (points[u as usize].distance_squared(q), u))
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .map_or(snapshot.nearest, |(_, u)| u);
    (best, searched)
}
