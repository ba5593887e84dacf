//! The renderer: one clean (noise-free, linear) image of a compiled scene, rows in parallel.
//!
//! With adaptive anti-aliasing (the default) a frame takes three passes:
//!
//! 1. *Coarse*: one ray through every second pixel centre in x and y, remembering what it
//!    hit — surface, face, texture colour — and the face's normal.
//! 2. *Centres*: a coarse sample's pixel keeps it; a pixel whose coarse cell (the 2×2 coarse samples around it) saw one
//!    thing throughout sees that thing too; its colour follows from the cell's colour and
//!    normal and its own ray direction, with no ray cast (faces are flat and one colour per
//!    texture cell, so this is what its ray would return). Other pixels cast their centre
//!    ray.
//! 3. *Edges*: a pixel whose centre hit differs from one of its 8 neighbours' is rendered
//!    again with the n×n pattern of [`Antialias`], averaged in linear light as a sensor
//!    integrates its pixel, so an edge's pixel holds the area-weighted mix of both sides —
//!    what puts a checkerboard corner to a few hundredths of a pixel.
//!
//! A straight edge that crosses a cell separates two of its corners, and one that crosses a
//! pixel separates its centre from a neighbour's, so no edge is missed; detail narrower
//! than 2 px between coarse samples can be. A 752×480 frame of the default scene takes
//! 313 k rays: 90 k coarse, 21 k centres, and 202 k for its 25 k edge pixels (7 %).

use rayon::prelude::*;

use crate::scene::{CompiledScene, Hit, Ray, Rgb};
use scanrig_core::geometry::{RigCamera, Vec3};

use super::rays::{RayMode, Rays};
use super::sampling::{Antialias, PIXEL_CENTRE};
use super::shading::Shading;

/// A rendered frame before the sensor: linear RGB per pixel, row by row, where 1.0 is
/// albedo 1 lit head-on (full scale at unit exposure). Nothing hit is black.
#[derive(Debug, Clone, PartialEq)]
pub struct CleanImage {
    width: u32,
    height: u32,
    rgb: Vec<[f32; 3]>,
    stats: RenderStats,
}

/// What a render cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RenderStats {
    pub rays_cast: u64,
    /// Pixels that got the full sub-pixel pattern.
    pub supersampled_pixels: u64,
}

impl CleanImage {
    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// All pixels, row by row.
    pub fn pixels(&self) -> &[[f32; 3]] {
        &self.rgb
    }

    /// Pixel (x, y); `None` outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[f32; 3]> {
        if x >= self.width {
            return None;
        }
        let index = y as usize * self.width as usize + x as usize;
        self.rgb.get(index).copied()
    }

    pub fn stats(&self) -> RenderStats {
        self.stats
    }
}

/// What a ray hit, as far as edges go — pixels with equal keys need no supersampling —
/// packed into one word so the edge tests compare integers: surface id in bits 32–63, face
/// in 24–31, texture colour (r, g, b) in 0–23.
type HitKey = u64;
/// The key of no hit: faces are 0..6, so no hit packs to it.
const NOTHING: HitKey = u64::MAX;

fn hit_key(hit: &Hit) -> HitKey {
    let [r, g, b] = hit.color.map(u64::from);
    u64::from(hit.surface.0) << 32 | u64::from(hit.face) << 24 | r << 16 | g << 8 | b
}

/// The texture colour of a key (not [`NOTHING`]).
fn key_color(key: HitKey) -> Rgb {
    [(key >> 16) as u8, (key >> 8) as u8, key as u8]
}

/// A sample: what it hit and the face's normal there.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    key: HitKey,
    normal: Vec3,
}

impl Seen {
    const NOTHING: Seen = Seen {
        key: NOTHING,
        normal: [0.0; 3],
    };
}

/// Coarse samples sit on every `COARSE_STEP`-th pixel centre.
const COARSE_STEP: usize = 2;

/// Renders one camera's view; build once per camera (the ray table is built here).
#[derive(Debug, Clone)]
pub struct Renderer {
    width: usize,
    height: usize,
    rays: Rays,
    antialias: Antialias,
    pattern: Vec<[f64; 2]>,
    shading: Shading,
}

impl Renderer {
    pub fn new(camera: &RigCamera, rays: RayMode, antialias: Antialias, shading: Shading) -> Self {
        Renderer {
            width: camera.model.width as usize,
            height: camera.model.height as usize,
            rays: Rays::new(camera, rays),
            antialias,
            pattern: antialias.pattern(),
            shading,
        }
    }

    /// The clean image of `scene`, rows rendered in parallel on rayon's current pool.
    pub fn render(&self, scene: &CompiledScene) -> CleanImage {
        let (w, h) = (self.width, self.height);
        let mut rgb = vec![[0.0f32; 3]; w * h];
        let samples = self.pattern.len();
        let stats = if self.antialias.adaptive && samples > 1 {
            self.render_adaptive(scene, &mut rgb)
        } else {
            rgb.par_chunks_mut(w.max(1))
                .enumerate()
                .for_each(|(y, row)| {
                    for (x, pixel) in row.iter_mut().enumerate() {
                        *pixel = self.supersample(scene, x, y, None);
                    }
                });
            RenderStats {
                rays_cast: (w * h * samples) as u64,
                supersampled_pixels: if samples > 1 { (w * h) as u64 } else { 0 },
            }
        };
        CleanImage {
            width: w as u32,
            height: h as u32,
            rgb,
            stats,
        }
    }

    /// The three passes of the module docs, into `rgb`.
    fn render_adaptive(&self, scene: &CompiledScene, rgb: &mut [[f32; 3]]) -> RenderStats {
        let (w, h) = (self.width.max(1), self.height);
        let coarse_w = w.div_ceil(COARSE_STEP);
        let coarse: Vec<Seen> = (0..h.div_ceil(COARSE_STEP) * coarse_w)
            .into_par_iter()
            .map(|k| {
                let (x, y) = ((k % coarse_w) * COARSE_STEP, (k / coarse_w) * COARSE_STEP);
                self.sample(scene, self.rays.centre(x, y)).0
            })
            .collect();

        let mut keys = vec![NOTHING; w * h];
        let centre_rays: usize = rgb
            .par_chunks_mut(w)
            .zip(keys.par_chunks_mut(w))
            .enumerate()
            .map(|(y, (rgb_row, key_row))| {
                let mut cast = 0;
                for (x, (pixel, key)) in rgb_row.iter_mut().zip(key_row).enumerate() {
                    let direction = self.rays.centre(x, y);
                    let known = coarse_sample(&coarse, coarse_w, x, y)
                        .or_else(|| uniform_cell(&coarse, coarse_w, x, y));
                    let seen = match (known, direction) {
                        (Some(seen), Some(direction)) => {
                            *pixel = self.shade(seen, direction);
                            seen
                        }
                        _ => {
                            cast += 1;
                            let (seen, colour) = self.sample(scene, direction);
                            *pixel = colour;
                            seen
                        }
                    };
                    *key = seen.key;
                }
                cast
            })
            .sum();

        let supersampled: usize = rgb
            .par_chunks_mut(w)
            .enumerate()
            .map(|(y, row)| {
                let mut count = 0;
                for (x, pixel) in row.iter_mut().enumerate() {
                    if on_edge(&keys, w, h, x, y) {
                        *pixel = self.supersample(scene, x, y, Some(*pixel));
                        count += 1;
                    }
                }
                count
            })
            .sum();
        RenderStats {
            rays_cast: (coarse.len() + centre_rays + supersampled * self.edge_rays()) as u64,
            supersampled_pixels: supersampled as u64,
        }
    }

    /// Rays an edge pixel costs: the pattern less its centre point, when it has one.
    fn edge_rays(&self) -> usize {
        self.pattern.len() - usize::from(self.pattern.contains(&PIXEL_CENTRE))
    }

    /// The mean of pixel (x, y)'s sub-samples. `centre` is the pixel-centre sample when
    /// known: odd n×n patterns have a point there (exactly: see `sampling`), which then
    /// costs no ray.
    fn supersample(
        &self,
        scene: &CompiledScene,
        x: usize,
        y: usize,
        centre: Option<[f32; 3]>,
    ) -> [f32; 3] {
        let mut sum = [0.0f32; 3];
        for &offset in &self.pattern {
            let c = match centre {
                Some(c) if offset == PIXEL_CENTRE => c,
                _ => self.sample(scene, self.rays.direction(x, y, offset)).1,
            };
            for (s, c) in sum.iter_mut().zip(c) {
                *s += c;
            }
        }
        let n = self.pattern.len() as f32;
        sum.map(|s| s / n)
    }

    /// One ray along the unit `direction` (`None`: the lens has none): what it hit and
    /// the light it brings back.
    fn sample(&self, scene: &CompiledScene, direction: Option<Vec3>) -> (Seen, [f32; 3]) {
        let Some(direction) = direction else {
            return (Seen::NOTHING, [0.0; 3]);
        };
        let ray = Ray {
            origin_m: self.rays.origin_m(),
            direction,
        };
        let Some(hit) = scene.nearest_hit(&ray, f64::INFINITY) else {
            return (Seen::NOTHING, [0.0; 3]);
        };
        let seen = Seen {
            key: hit_key(&hit),
            normal: hit.normal,
        };
        (seen, self.shade(seen, direction))
    }

    /// The light from what `seen` describes, along the unit `direction`.
    fn shade(&self, seen: Seen, direction: Vec3) -> [f32; 3] {
        if seen.key == NOTHING {
            return [0.0; 3];
        }
        self.shading
            .radiance(key_color(seen.key), seen.normal, direction)
    }
}

/// The coarse sample at pixel (x, y)'s centre, if one was taken there.
fn coarse_sample(coarse: &[Seen], coarse_w: usize, x: usize, y: usize) -> Option<Seen> {
    let on_grid = x.is_multiple_of(COARSE_STEP) && y.is_multiple_of(COARSE_STEP);
    on_grid
        .then(|| {
            coarse
                .get((y / COARSE_STEP) * coarse_w + x / COARSE_STEP)
                .copied()
        })
        .flatten()
}

/// The coarse cell around pixel (x, y) when its four corners saw the same thing; `None`
/// when they differ or the cell is cut by the image border.
fn uniform_cell(coarse: &[Seen], coarse_w: usize, x: usize, y: usize) -> Option<Seen> {
    let (i, j) = (x / COARSE_STEP, y / COARSE_STEP);
    if i + 1 >= coarse_w {
        return None;
    }
    let at = |i: usize, j: usize| coarse.get(j * coarse_w + i).copied();
    let first = at(i, j)?;
    [at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)]
        .into_iter()
        .all(|corner| corner.is_some_and(|c| c.key == first.key))
        .then_some(first)
}

/// Whether pixel (x, y)'s centre hit differs from one of its 8 neighbours'.
fn on_edge(keys: &[HitKey], w: usize, h: usize, x: usize, y: usize) -> bool {
    let own = keys[y * w + x];
    if x > 0 && y > 0 && x + 1 < w && y + 1 < h {
        let i = y * w + x;
        return [i - w - 1, i - 1, i + w - 1]
            .into_iter()
            .any(|start| keys[start..start + 3].iter().any(|&k| k != own));
    }
    (y.saturating_sub(1)..=(y + 1).min(h - 1))
        .any(|ny| (x.saturating_sub(1)..=(x + 1).min(w - 1)).any(|nx| keys[ny * w + nx] != own))
}
