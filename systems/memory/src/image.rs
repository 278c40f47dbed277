//! A plain RGB8 image and its deterministic PNG encoding.

/// An 8-bit RGB image, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    pub width: u32,
    pub height: u32,
    /// `width * height * 3` bytes.
    pub data: Vec<u8>,
}

impl RgbImage {
    pub fn new(width: u32, height: u32, fill: [u8; 3]) -> Self {
        let n = width as usize * height as usize;
        let mut data = Vec::with_capacity(n * 3);
        for _ in 0..n {
            data.extend_from_slice(&fill);
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// The pixel at (x, y).
    pub fn get(&self, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Set the pixel at (x, y); coordinates outside the image are ignored.
    pub fn put(&mut self, x: i32, y: i32, c: [u8; 3]) {
        if x < 0 || y < 0 || x >= self.width as i32 || y >= self.height as i32 {
            return;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        self.data[i..i + 3].copy_from_slice(&c);
    }

    /// PNG bytes: RGB8, fixed `Fast` compression and filter, no metadata chunks (no time, no
    /// text), so equal pixels give equal bytes.
    pub fn to_png(&self) -> Vec<u8> {
        encode_rgb_png(self.width, self.height, &self.data)
    }
}

/// Encode RGB8 pixels as a PNG with fixed settings.
pub fn encode_rgb_png(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    assert_eq!(
        rgb.len(),
        width as usize * height as usize * 3,
        "RGB8 buffer size"
    );
    let mut out = Vec::with_capacity(rgb.len() / 8 + 256);
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    // Writing into a Vec only fails on invalid headers, which the sizes above rule out.
    let mut w = enc.write_header().expect("PNG header");
    w.write_image_data(rgb).expect("PNG data");
    w.finish().expect("PNG end");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trips() {
        let mut img = RgbImage::new(5, 3, [1, 2, 3]);
        img.put(4, 2, [200, 100, 50]);
        img.put(-1, 0, [9, 9, 9]);
        img.put(5, 0, [9, 9, 9]);
        let bytes = img.to_png();
        assert_eq!(bytes, img.to_png());
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (5, 3));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(&buf[..info.buffer_size()], &img.data[..]);
    }
}
