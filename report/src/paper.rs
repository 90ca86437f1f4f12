//! The paper's numbers (Tables 3 and 4, Section IV) the report sets ours beside.

/// Table 3: (start, iteration 1 mpg, after 5000 iterations mpg).
pub const TABLE3: [(&str, f64, f64); 3] = [
    ("cold", 36.6, 59.4),
    ("heuristic", 42.0, 59.6),
    ("ecms", 51.0, 59.5),
];
/// Iterations to the converged economy: cold 800, ECMS warm start 250 (68.8 % fewer).
pub const ITER_COLD: f64 = 800.0;
pub const ITER_ECMS: f64 = 250.0;
/// Table 4 and Section IV: (cycle, ECMS mpg, trained Q-learning mpg).
pub const TABLE4: [(&str, f64, f64); 3] = [
    ("udds", 54.6, 59.0),
    ("wltc", 36.6, 42.5),
    ("hwfet", 53.1, 58.3),
];
