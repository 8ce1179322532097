//! Gated one-to-one assignment: the Kuhn-Munkres (Hungarian) algorithm of the `pathfinding`
//! crate on a cost matrix where some pairs may not be matched at all.
//!
//! Rows and columns are matched one to one at the least total cost; a row may also stay
//! unmatched, at a cost of `gate` (the price of leaving it out), so a pair is only ever matched
//! when its cost is below the gate and matching it lowers the total. Pairs given as `None` are
//! never matched. The square problem handed to Kuhn-Munkres is `R x (C + R)`: the `C` real
//! columns, then `R` "unmatched" columns every row may take at cost `gate`; a pair the caller
//! forbade costs more than that, so it never wins over leaving the row out.

use pathfinding::prelude::{kuhn_munkres_min, Matrix};

/// Costs are rounded to this many units per unit of cost (integers: Kuhn-Munkres needs an
/// ordered, exactly summable type; 1/1000 of a pixel or a millimetre is below any precision the
/// inputs carry).
const SCALE: f64 = 1000.0;

/// The least-cost matching of rows to columns. `cost[r][c]` is the cost of matching row `r` to
/// column `c` (`None`: not allowed; a cost at or above `gate` is never matched either); each row
/// and each column is matched at most once. Returns, per row, its column.
///
/// # Shapes
/// - `cost`: (R, C)
/// - returns (R,)
pub fn assign_min(cost: &[Vec<Option<f32>>], columns: usize, gate: f32) -> Vec<Option<usize>> {
    let rows = cost.len();
    if rows == 0 || columns == 0 {
        return vec![None; rows];
    }
    let unmatched = (gate as f64 * SCALE).round() as i64;
    let forbidden = 2 * unmatched + 1;
    let mut m = Matrix::new(rows, columns + rows, unmatched);
    for (r, row) in cost.iter().enumerate() {
        assert_eq!(
            row.len(),
            columns,
            "cost row {r} has {} columns, expected {columns}",
            row.len()
        );
        for (c, v) in row.iter().enumerate() {
            m[(r, c)] = match v {
                Some(v) if v.is_finite() && *v < gate => (*v as f64 * SCALE).round() as i64,
                _ => forbidden,
            };
        }
    }
    let (_, cols) = kuhn_munkres_min(&m);
    cols.into_iter()
        .enumerate()
        .map(|(r, c)| (c < columns && m[(r, c)] < unmatched).then_some(c))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_least_total_cost_wins_over_each_row_s_favourite() {
        // both rows like column 0 best; the total is least with row 1 there
        let cost = vec![vec![Some(10.0), Some(12.0)], vec![Some(11.0), Some(40.0)]];
        assert_eq!(assign_min(&cost, 2, 80.0), vec![Some(1), Some(0)]);
    }

    #[test]
    fn forbidden_and_gated_pairs_leave_rows_out() {
        let cost = vec![vec![None, Some(90.0)], vec![Some(5.0), None], vec![Some(6.0), Some(7.0)]];
        // row 0 has only a pair over the gate; rows 1 and 2 compete for column 0
        assert_eq!(assign_min(&cost, 2, 80.0), vec![None, Some(0), Some(1)]);
        // more columns than rows, and no rows
        assert_eq!(assign_min(&[vec![Some(3.0), Some(1.0), Some(2.0)]], 3, 80.0), vec![Some(1)]);
        assert!(assign_min(&[], 3, 80.0).is_empty());
        assert_eq!(assign_min(&[vec![]], 0, 80.0), vec![None]);
    }

    #[test]
    fn leaving_a_row_out_is_worth_the_gate() {
        // matching both costs 50 + 70 = 120; matching row 1 alone to column 0 and leaving row 0
        // out costs 1 + 80 = 81: cheaper
        let cost = vec![vec![Some(50.0)], vec![Some(1.0)]];
        assert_eq!(assign_min(&cost, 1, 80.0), vec![None, Some(0)]);
        let cost = vec![vec![Some(50.0), None], vec![Some(1.0), Some(70.0)]];
        assert_eq!(assign_min(&cost, 2, 80.0), vec![None, Some(0)]);
    }
}
