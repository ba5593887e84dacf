//! What a surface looks like: a flat colour or a procedural texture evaluated at surface
//! coordinates (metres in the surface's own plane), so a rendered poster has detail at any
//! distance without image files.

use serde::{Deserialize, Serialize};

use super::SceneError;
use super::error::check;
use scanrig_core::numerics::rng;

/// 8-bit sRGB colour.
pub type Rgb = [u8; 3];

/// A surface's appearance. In a scene file either `paint = [r, g, b]` or a texture table
/// `paint = { kind = "rings", ... }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "an RGB colour [r, g, b] or a texture table with a `kind`"
)]
pub enum Paint {
    Color(Rgb),
    Texture(Texture),
}

/// Procedural textures: features a camera can match, and a known layout to check renders.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Texture {
    /// Concentric rings about `centre_m`, each `period_m` wide, cycling through `colors`.
    Rings {
        centre_m: [f64; 2],
        period_m: f64,
        colors: Vec<Rgb>,
    },
    /// Square cells of side `cell_m`, each a colour from `colors` picked by a hash of the
    /// cell and `seed` (a "Mondrian" poster).
    Blocks {
        cell_m: f64,
        seed: u32,
        colors: Vec<Rgb>,
    },
}

/// Shown where a texture has no colours (never after validation).
const MISSING_COLOR: Rgb = [255, 0, 255];

impl Paint {
    /// The colour at surface coordinates `uv_m`.
    pub fn color_at(&self, uv_m: [f64; 2]) -> Rgb {
        let [u, v] = uv_m;
        let (colors, index) = match self {
            Paint::Color(c) => return *c,
            Paint::Texture(Texture::Rings {
                centre_m,
                period_m,
                colors,
            }) => {
                let r = (u - centre_m[0]).hypot(v - centre_m[1]);
                (colors, (r / period_m) as u64)
            }
            Paint::Texture(Texture::Blocks {
                cell_m,
                seed,
                colors,
            }) => {
                let cell = |x: f64| (x / cell_m).floor() as i64 as u64;
                (colors, rng::hash(&[u64::from(*seed), cell(u), cell(v)]))
            }
        };
        let n = colors.len().max(1) as u64;
        let i = usize::try_from(index % n).unwrap_or(0);
        colors.get(i).copied().unwrap_or(MISSING_COLOR)
    }

    pub(crate) fn validate(&self) -> Result<(), SceneError> {
        let (size_field, size, colors) = match self {
            Paint::Color(_) => return Ok(()),
            Paint::Texture(Texture::Rings {
                centre_m,
                period_m,
                colors,
            }) => {
                check::finite("centre_m", centre_m)?;
                ("period_m", *period_m, colors)
            }
            Paint::Texture(Texture::Blocks { cell_m, colors, .. }) => ("cell_m", *cell_m, colors),
        };
        check::positive(size_field, &[size])?;
        if colors.is_empty() {
            return Err(SceneError::field("colors", "needs at least one colour"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rings_cycle_outwards() {
        let paint = Paint::Texture(Texture::Rings {
            centre_m: [0.0, 0.0],
            period_m: 0.1,
            colors: vec![[1, 1, 1], [2, 2, 2], [3, 3, 3]],
        });
        assert_eq!(paint.color_at([0.05, 0.0]), [1, 1, 1]);
        assert_eq!(paint.color_at([0.0, -0.15]), [2, 2, 2]);
        assert_eq!(paint.color_at([0.25, 0.0]), [3, 3, 3]);
        assert_eq!(paint.color_at([0.35, 0.0]), [1, 1, 1]);
    }

    #[test]
    fn blocks_are_constant_within_a_cell_and_vary_between_cells() {
        let paint = Paint::Texture(Texture::Blocks {
            cell_m: 0.1,
            seed: 3,
            colors: (0..8).map(|i| [i, 0, 0]).collect(),
        });
        assert_eq!(paint.color_at([0.01, 0.02]), paint.color_at([0.09, 0.08]));
        let distinct: std::collections::BTreeSet<Rgb> = (0..20)
            .map(|i| paint.color_at([0.1 * f64::from(i) + 0.05, -0.05]))
            .collect();
        assert!(distinct.len() > 3);
    }

    #[test]
    fn invalid_textures_name_the_field() {
        let e = Paint::Texture(Texture::Blocks {
            cell_m: 0.0,
            seed: 0,
            colors: vec![[0; 3]],
        })
        .validate()
        .expect_err("zero cell");
        assert_eq!(e.field_path(), Some("cell_m"));
        let e = Paint::Texture(Texture::Rings {
            centre_m: [0.0; 2],
            period_m: 1.0,
            colors: vec![],
        })
        .validate()
        .expect_err("no colours");
        assert_eq!(e.field_path(), Some("colors"));
    }
}
