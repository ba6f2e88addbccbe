//! Modified Butterfly subdivision (uniform and adaptive) and its linear operator.
