//! Deterministic colours: one per law id, and a sequential map for scalar fields.

/// An sRGB colour.
pub(crate) type Rgb = (u8, u8, u8);

/// Colour of law `id`: hues advance by the golden angle so that neighbouring ids differ
/// strongly, with three lightness levels to separate ids whose hues come close again.
pub(crate) fn law_colour(id: usize) -> Rgb {
    const GOLDEN: f64 = 0.618_033_988_749_895;
    let hue = (id as f64 * GOLDEN).fract();
    let light = [0.62, 0.50, 0.74][id % 3];
    let sat = [0.65, 0.55, 0.60][(id / 3) % 3];
    hsl_to_rgb(hue, sat, light)
}

fn hsl_to_rgb(h: f64, s: f64, l: f64) -> Rgb {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = h * 6.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let q = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    (q(r), q(g), q(b))
}

/// Control points of the map (viridis, sampled at nine equally spaced levels).
const MAP: [Rgb; 9] = [
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
];

/// Colour of `t` in `[0, 1]` (clamped) on the sequential map, linear between control points.
pub(crate) fn map_colour(t: f64) -> Rgb {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = t * (MAP.len() - 1) as f64;
    let i = (s.floor() as usize).min(MAP.len() - 2);
    let f = s - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (MAP[i], MAP[i + 1]);
    (mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn law_colours_are_deterministic_and_distinct_nearby() {
        assert_eq!(law_colour(7), law_colour(7));
        for i in 0..50 {
            assert_ne!(law_colour(i), law_colour(i + 1));
        }
    }

    #[test]
    fn map_ends_and_clamping() {
        assert_eq!(map_colour(0.0), MAP[0]);
        assert_eq!(map_colour(1.0), MAP[8]);
        assert_eq!(map_colour(-3.0), MAP[0]);
        assert_eq!(map_colour(7.0), MAP[8]);
        assert_eq!(map_colour(0.5), MAP[4]);
        assert_eq!(map_colour(f64::NAN), MAP[0]);
    }
}
