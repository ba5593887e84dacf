//! The float images the detector works on: the grey image as `f32`, its Gaussian blur,
//! bilinear samples and central-difference gradients.

/// A float image, row-major.
#[derive(Debug, Clone)]
pub(super) struct FloatImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl FloatImage {
    pub fn from_gray(image: &image::GrayImage) -> FloatImage {
        FloatImage {
            width: image.width() as usize,
            height: image.height() as usize,
            data: image.as_raw().iter().map(|&v| f32::from(v)).collect(),
        }
    }

    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample; `None` outside.
    pub fn sample(&self, x: f32, y: f32) -> Option<f32> {
        if x.is_nan() || y.is_nan() || x < 0.0 || y < 0.0 {
            return None;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        if x0 + 1 >= self.width || y0 + 1 >= self.height {
            return None;
        }
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let top = self.at(x0, y0) * (1.0 - fx) + self.at(x0 + 1, y0) * fx;
        let bottom = self.at(x0, y0 + 1) * (1.0 - fx) + self.at(x0 + 1, y0 + 1) * fx;
        Some(top * (1.0 - fy) + bottom * fy)
    }

    /// Bilinear sample at an `f64` point; `None` outside.
    pub fn sample_at(&self, p: [f64; 2]) -> Option<f32> {
        self.sample(p[0] as f32, p[1] as f32)
    }

    /// The part `[x0, x1) × [y0, y1)`, clamped to the image (at least one pixel).
    pub fn crop(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> FloatImage {
        let (x0, y0) = (x0.min(self.width - 1), y0.min(self.height - 1));
        let (x1, y1) = (x1.clamp(x0 + 1, self.width), y1.clamp(y0 + 1, self.height));
        FloatImage {
            width: x1 - x0,
            height: y1 - y0,
            data: (y0..y1)
                .flat_map(|y| &self.data[y * self.width + x0..y * self.width + x1])
                .copied()
                .collect(),
        }
    }

    /// Separable Gaussian blur, borders clamped.
    pub fn gaussian(&self, sigma: f32) -> FloatImage {
        let radius = (3.0 * sigma).ceil() as isize;
        let kernel: Vec<f32> = (-radius..=radius)
            .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
            .collect();
        let total: f32 = kernel.iter().sum();
        let kernel: Vec<f32> = kernel.iter().map(|k| k / total).collect();
        let (w, h) = (self.width as isize, self.height as isize);
        // Rows padded with their end values, so both passes run the same tap-by-tap loop over
        // whole rows (which vectorises), the taps added in the same order as per pixel.
        let mut tmp = vec![0.0f32; self.data.len()];
        let mut padded = vec![0.0f32; (w + 2 * radius) as usize];
        for y in 0..h {
            let row = &self.data[(y * w) as usize..((y + 1) * w) as usize];
            for (i, p) in padded.iter_mut().enumerate() {
                *p = row[(i as isize - radius).clamp(0, w - 1) as usize];
            }
            let dst = &mut tmp[(y * w) as usize..((y + 1) * w) as usize];
            for (k, &kv) in kernel.iter().enumerate() {
                add_scaled(dst, &padded[k..], kv);
            }
        }
        let mut out = vec![0.0f32; self.data.len()];
        for y in 0..h {
            for (k, &kv) in kernel.iter().enumerate() {
                let yi = (y + k as isize - radius).clamp(0, h - 1);
                let src = &tmp[(yi * w) as usize..((yi + 1) * w) as usize];
                add_scaled(&mut out[(y * w) as usize..((y + 1) * w) as usize], src, kv);
            }
        }
        FloatImage {
            width: self.width,
            height: self.height,
            data: out,
        }
    }

    /// Central-difference gradients (gx, gy); zero on the border. `origin` is where this
    /// image's first pixel lies in the image it was cropped from.
    pub fn gradients(&self, origin: [usize; 2]) -> Gradients {
        let (w, h) = (self.width, self.height);
        let mut g = vec![[0.0f32; 2]; w * h];
        for y in 1..h.saturating_sub(1) {
            for x in 1..w - 1 {
                g[y * w + x] = [
                    0.5 * (self.at(x + 1, y) - self.at(x - 1, y)),
                    0.5 * (self.at(x, y + 1) - self.at(x, y - 1)),
                ];
            }
        }
        Gradients {
            origin,
            width: w,
            height: h,
            g,
        }
    }
}

/// `dst += weight · src` over `dst`'s length: one tap of a blur over a whole row, in a loop
/// that vectorises.
fn add_scaled(dst: &mut [f32], src: &[f32], weight: f32) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d += weight * s;
    }
}

/// Image gradients on the pixel grid of a part of an image.
pub(super) struct Gradients {
    /// The part's first pixel in the whole image.
    pub origin: [usize; 2],
    pub width: usize,
    pub height: usize,
    pub g: Vec<[f32; 2]>,
}
