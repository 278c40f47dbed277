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
        let data = fill.repeat(width as usize * height as usize);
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

/// Encode RGB8 pixels as a PNG with fixed settings: the bytes the `png` crate (0.18) writes
/// with `Compression::Fast` (adaptive row filter, `fdeflate` compression) and no metadata,
/// produced here with one fused pass per row for the filter choice instead of the crate's eight
/// (the tests compare both encoders byte for byte).
pub fn encode_rgb_png(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    let row = width as usize * 3;
    assert_eq!(rgb.len(), row * height as usize, "RGB8 buffer size");
    assert!(width > 0 && height > 0, "PNG sides are positive");
    let zlib = zlib_rows(row, rgb);
    let mut out = Vec::with_capacity(zlib.len() + 57);
    out.extend_from_slice(&[137, 80, 78, 71, 13, 10, 26, 10]);
    let mut ihdr = [0u8; 13];
    ihdr[..4].copy_from_slice(&width.to_be_bytes());
    ihdr[4..8].copy_from_slice(&height.to_be_bytes());
    ihdr[8] = 8; // bit depth
    ihdr[9] = 2; // colour type RGB; compression, filter method and interlace 0
    chunk(&mut out, b"IHDR", &ihdr);
    // One IDAT up to 2^31 - 1 bytes, as the crate splits.
    for part in zlib.chunks((u32::MAX >> 1) as usize) {
        chunk(&mut out, b"IDAT", part);
    }
    chunk(&mut out, b"IEND", &[]);
    out
}

fn chunk(out: &mut Vec<u8>, name: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    out.extend_from_slice(name);
    out.extend_from_slice(data);
    let mut crc = crc32fast::Hasher::new();
    crc.update(name);
    crc.update(data);
    out.extend_from_slice(&crc.finalize().to_be_bytes());
}

/// The zlib stream of the filtered rows: each row as one `write_data` call of its filter byte
/// and filtered bytes, falling back to stored blocks when compression would not shrink it.
fn zlib_rows(row: usize, rgb: &[u8]) -> Vec<u8> {
    let height = rgb.len() / row;
    let io = |e: std::io::Error| -> ! { panic!("writing into a Vec: {e}") };
    let mut z = fdeflate::Compressor::new(std::io::Cursor::new(Vec::with_capacity(rgb.len() / 8)))
        .unwrap_or_else(|e| io(e));
    let zeros = vec![0u8; row];
    let mut current = vec![0u8; row + 1];
    let mut prev: &[u8] = &zeros;
    for line in rgb.chunks_exact(row) {
        current[0] = filter_row(prev, line, &mut current[1..]) as u8;
        z.write_data(&current).unwrap_or_else(|e| io(e));
        prev = line;
    }
    let compressed = z.finish().unwrap_or_else(|e| io(e)).into_inner();
    if compressed.len() <= fdeflate::StoredOnlyCompressor::<()>::compressed_size((row + 1) * height)
    {
        return compressed;
    }
    let mut s = fdeflate::StoredOnlyCompressor::new(std::io::Cursor::new(Vec::new()))
        .unwrap_or_else(|e| io(e));
    for line in rgb.chunks_exact(row) {
        s.write_data(&[0]).unwrap_or_else(|e| io(e));
        s.write_data(line).unwrap_or_else(|e| io(e));
    }
    s.finish().unwrap_or_else(|e| io(e)).into_inner()
}

/// PNG row filter types.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
enum RowFilter {
    Sub = 1,
    Up = 2,
    Avg = 3,
    Paeth = 4,
}

/// Bytes per pixel.
const BPP: usize = 3;

/// The Paeth predictor in the form the `png` crate uses (FPNGE's, exact).
#[inline(always)]
fn paeth(a: u8, b: u8, c: u8) -> u8 {
    let pa = b.max(c) - c.min(b);
    let pb = a.max(c) - c.min(a);
    let pc = if (a < c) == (c < b) {
        pa.max(pb) - pa.min(pb)
    } else {
        255
    };
    if pa <= pb && pa <= pc {
        a
    } else if pb <= pc {
        b
    } else {
        c
    }
}

#[inline(always)]
fn avg(a: u8, b: u8) -> u8 {
    (a & b) + ((a ^ b) >> 1)
}

#[inline(always)]
fn cost(x: u8) -> u32 {
    (x as i8).unsigned_abs() as u32
}

/// Sum of the costs of 32 residuals (wrapping adds: no overflow checks in the loop, so it
/// vectorises in debug-assertion builds too; the sum is at most 32 * 128).
#[inline(always)]
fn cost32(r: &[u8; 32]) -> u32 {
    let mut acc = 0u32;
    for &v in r {
        acc = acc.wrapping_add(cost(v));
    }
    acc
}

/// Chunk length of the vectorised loops.
const CH: usize = 32;

/// Filter one row as the `png` crate's adaptive filter does: the cost of a filter is the sum of
/// its residuals read as signed bytes; of Up, Sub, Avg and Paeth (in that order) the first with
/// cost 0 wins, otherwise the last with the least cost. The four costs come from one pass over
/// the row (the crate filters four times and sums four times).
fn filter_row(prev: &[u8], cur: &[u8], out: &mut [u8]) -> RowFilter {
    let n = cur.len();
    if cur == prev {
        out.fill(0);
        return RowFilter::Up;
    }
    // Costs [up, sub, avg, paeth]; the first pixel has no left neighbour (a = c = 0).
    let mut k = [0u32; 4];
    for i in 0..BPP.min(n) {
        let (b, x) = (prev[i], cur[i]);
        k[0] += cost(x.wrapping_sub(b));
        k[1] += cost(x);
        k[2] += cost(x.wrapping_sub(b >> 1));
        k[3] += cost(x.wrapping_sub(paeth(0, b, 0)));
    }
    if n > BPP {
        let (x, b) = (&cur[BPP..], &prev[BPP..]);
        let (a, c) = (&cur[..n - BPP], &prev[..n - BPP]);
        let mut s = [0u32; 4];
        for (((x, a), b), c) in x
            .chunks_exact(CH)
            .zip(a.chunks_exact(CH))
            .zip(b.chunks_exact(CH))
            .zip(c.chunks_exact(CH))
        {
            let mut r = [0u8; CH];
            for i in 0..CH {
                r[i] = x[i].wrapping_sub(b[i]);
            }
            s[0] = s[0].wrapping_add(cost32(&r));
            for i in 0..CH {
                r[i] = x[i].wrapping_sub(a[i]);
            }
            s[1] = s[1].wrapping_add(cost32(&r));
            for i in 0..CH {
                r[i] = x[i].wrapping_sub(avg(a[i], b[i]));
            }
            s[2] = s[2].wrapping_add(cost32(&r));
            for i in 0..CH {
                r[i] = x[i].wrapping_sub(paeth(a[i], b[i], c[i]));
            }
            s[3] = s[3].wrapping_add(cost32(&r));
        }
        for f in 0..4 {
            k[f] += s[f];
        }
        for i in x.len() / CH * CH..x.len() {
            k[0] += cost(x[i].wrapping_sub(b[i]));
            k[1] += cost(x[i].wrapping_sub(a[i]));
            k[2] += cost(x[i].wrapping_sub(avg(a[i], b[i])));
            k[3] += cost(x[i].wrapping_sub(paeth(a[i], b[i], c[i])));
        }
    }
    const ORDER: [RowFilter; 4] = [
        RowFilter::Up,
        RowFilter::Sub,
        RowFilter::Avg,
        RowFilter::Paeth,
    ];
    let choice = match k.iter().position(|&c| c == 0) {
        Some(f) => ORDER[f],
        None => {
            let min = *k.iter().min().expect("four costs");
            ORDER[k.iter().rposition(|&c| c == min).expect("a least cost")]
        }
    };
    match choice {
        RowFilter::Up => apply(prev, cur, out, |_, b, _| b),
        RowFilter::Sub => apply(prev, cur, out, |a, _, _| a),
        RowFilter::Avg => apply(prev, cur, out, |a, b, _| avg(a, b)),
        RowFilter::Paeth => apply(prev, cur, out, paeth),
    }
    choice
}

/// Write the residuals `x - predict(a, b, c)` of a row (a: left, b: up, c: up-left; 0 outside).
#[inline(always)]
fn apply(prev: &[u8], cur: &[u8], out: &mut [u8], predict: impl Fn(u8, u8, u8) -> u8) {
    let n = cur.len();
    let h = BPP.min(n);
    for i in 0..h {
        out[i] = cur[i].wrapping_sub(predict(0, prev[i], 0));
    }
    if n <= BPP {
        return;
    }
    let (x, b) = (&cur[BPP..], &prev[BPP..]);
    let (a, c) = (&cur[..n - BPP], &prev[..n - BPP]);
    let o = &mut out[BPP..];
    let m = x.len() / CH * CH;
    for ((((o, x), a), b), c) in o
        .chunks_exact_mut(CH)
        .zip(x.chunks_exact(CH))
        .zip(a.chunks_exact(CH))
        .zip(b.chunks_exact(CH))
        .zip(c.chunks_exact(CH))
    {
        for i in 0..CH {
            o[i] = x[i].wrapping_sub(predict(a[i], b[i], c[i]));
        }
    }
    for i in m..x.len() {
        o[i] = x[i].wrapping_sub(predict(a[i], b[i], c[i]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `png` crate's encoder at the settings [`encode_rgb_png`] reproduces.
    fn reference_png(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut w = enc.write_header().unwrap();
        w.write_image_data(rgb).unwrap();
        w.finish().unwrap();
        out
    }

    /// A deterministic pseudo-random byte stream (xorshift).
    fn noise(seed: u64, n: usize) -> Vec<u8> {
        let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect()
    }

    #[test]
    fn encoder_writes_the_png_crates_bytes() {
        // Flat, striped, gradient, noisy and mixed images, every filter type winning somewhere,
        // odd sizes down to one pixel, and pure noise (stored-block fallback).
        let mut cases: Vec<(u32, u32, Vec<u8>)> = vec![];
        for (w, h) in [
            (1, 1),
            (1, 7),
            (7, 1),
            (2, 3),
            (11, 13),
            (224, 224),
            (224, 181),
            (97, 61),
        ] {
            let n = (w * h * 3) as usize;
            cases.push((w, h, vec![200; n]));
            cases.push((w, h, (0..n).map(|i| (i * 7 % 251) as u8).collect()));
            cases.push((
                w,
                h,
                (0..n)
                    .map(|i| ((i / 3) % w as usize * 255 / w as usize) as u8)
                    .collect(),
            ));
            cases.push((
                w,
                h,
                (0..n)
                    .map(|i| ((i / (w as usize * 3)) * 3 + i % 3) as u8)
                    .collect(),
            ));
            cases.push((w, h, noise(w as u64 * 31 + h as u64, n)));
            let mut mixed = vec![180u8; n];
            let nz = noise(h as u64, n);
            for (i, m) in mixed.iter_mut().enumerate() {
                let (x, y) = ((i / 3) as u32 % w, (i / 3) as u32 / w);
                if (x / 5 + y / 4) % 3 == 0 {
                    *m = nz[i] / 8 + 100;
                } else if x % 9 == 0 {
                    *m = (y * 3) as u8;
                }
            }
            cases.push((w, h, mixed));
        }
        let mut filters = [0usize; 5];
        for (w, h, px) in &cases {
            let ours = encode_rgb_png(*w, *h, px);
            assert_eq!(ours, reference_png(*w, *h, px), "{w}x{h}");
            let row = *w as usize * 3;
            let mut prev = vec![0; row];
            let mut out = vec![0; row];
            for line in px.chunks_exact(row) {
                filters[filter_row(&prev, line, &mut out) as usize] += 1;
                prev = line.to_vec();
            }
        }
        assert!(
            filters[1..].iter().all(|&n| n > 0),
            "filters used: {filters:?}"
        );
    }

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
