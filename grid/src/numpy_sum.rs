//! numpy's `sum` of a float array, bit for bit: pairwise summation, blocks of 8 unrolled, 128
//! elements per leaf, in the array's own precision. Grid2Op normalises the opponent's attack
//! weights with it (float64) and sums the L2RPN 2020 score's costs and loads with it (float32);
//! the same rounding gives the same draws and the same score.

use std::ops::{Add, AddAssign};

/// `np.sum(a)` for a contiguous float32 or float64 array.
pub fn numpy_sum<T: Copy + Default + Add<Output = T> + AddAssign>(a: &[T]) -> T {
    let n = a.len();
    if n < 8 {
        return a.iter().fold(T::default(), |s, x| s + *x);
    }
    if n <= 128 {
        let mut r = [T::default(); 8];
        r.copy_from_slice(&a[..8]);
        let full = n - n % 8;
        for i in (8..full).step_by(8) {
            for j in 0..8 {
                r[j] += a[i + j];
            }
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for x in &a[full..] {
            res += *x;
        }
        return res;
    }
    let mut half = n / 2;
    half -= half % 8;
    numpy_sum(&a[..half]) + numpy_sum(&a[half..])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float64_sums_are_numpys() {
        // numpy 2.4: np.sum(np.array([0.1 * (k + 1) ** 1.5 for k in range(n)])) for n = 10, 20, 300
        let a = |n: usize| (0..n).map(|k| 0.1 * ((k + 1) as f64).powf(1.5)).collect::<Vec<f64>>();
        assert_eq!(numpy_sum(&a(10)), 14.26723106687563);
        assert_eq!(numpy_sum(&a(20)), 76.07966499642089);
        assert_eq!(numpy_sum(&a(300)), 62613.85065145571);
        assert_eq!(numpy_sum(&[0.5, 0.25]), 0.75);
    }

    #[test]
    // numpy's float32 sums as numpy prints them (the nearest f32 is what is compared)
    #[allow(clippy::excessive_precision)]
    fn float32_sums_are_numpys() {
        // the same values as float32: np.array([...], dtype=np.float32).sum()
        let a = |n: usize| (0..n).map(|k| (0.1 * ((k + 1) as f64).powf(1.5)) as f32).collect::<Vec<f32>>();
        assert_eq!(numpy_sum(&a(10)), 14.267231);
        assert_eq!(numpy_sum(&a(300)), 62613.84375);
        assert_eq!(numpy_sum(&a(1300)), 2439696.75);
    }
}
