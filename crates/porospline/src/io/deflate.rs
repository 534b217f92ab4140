//! Raw deflate on the pool: a stream cut into fixed chunks, each compressed on its own thread
//! with the 32 KiB before it as its dictionary (as pigz does), the chunks written in order.
//!
//! A chunk ends with a sync flush (an empty stored block), so the chunks' outputs join into
//! one deflate stream; [`END`], an empty final block, closes it. The chunks start at fixed
//! offsets of their segment, so the bytes are the same on any thread count and whatever sizes
//! the input arrives in. A 3MF model is written as several segments (the same cuts in memory
//! and streamed), their checksums combined.

use std::io::Write;

use flate2::{Compress, Compression, FlushCompress};
use rayon::prelude::*;

/// Input bytes per task.
const CHUNK: usize = 256 * 1024;
/// The deflate window: each chunk is primed with this much of the input before it.
const WINDOW: usize = 32 * 1024;
/// Level 3: measured on the default scaffold (470k triangles), 3MF writing took 0.29 s
/// against level 6's 0.72 s, for a file 6.6 % larger.
const LEVEL: u32 = 3;

/// The deflate stream's last block: final, fixed codes, empty.
pub(super) const END: [u8; 2] = [0x03, 0x00];

/// The checksum and length of what a segment (or several, joined) compressed: the CRC-32
/// hasher, which counts the bytes too.
#[derive(Clone, Default)]
pub(super) struct Summary {
    crc: crc32fast::Hasher,
}

impl Summary {
    /// `next`'s input, after this one's.
    pub(super) fn then(mut self, next: &Summary) -> Summary {
        self.crc.combine(&next.crc);
        self
    }

    /// The CRC-32 of the input.
    pub(super) fn crc(&self) -> u32 {
        self.crc.clone().finalize()
    }

    /// The input's length in bytes.
    pub(super) fn len(&self) -> u64 {
        self.crc.total_len()
    }
}

/// A segment of a deflate stream: what is written to it is compressed, in parallel, onto `out`.
/// Until [`DeflateSegment::finish`], the chunk being filled is held back, so a segment dropped
/// without it leaves an incomplete stream (the callers then drop the staged file too).
pub(super) struct DeflateSegment<W: Write> {
    out: W,
    /// The input not yet compressed, after `primed` bytes already compressed (the dictionary
    /// of the next chunk).
    pending: Vec<u8>,
    primed: usize,
    /// Chunks compressed at a time.
    batch: usize,
    summary: Summary,
}

impl<W: Write> DeflateSegment<W> {
    /// Starts a segment on `out`.
    pub(super) fn new(out: W) -> DeflateSegment<W> {
        DeflateSegment {
            out,
            pending: Vec::new(),
            primed: 0,
            batch: 4 * rayon::current_num_threads().max(1),
            summary: Summary::default(),
        }
    }

    /// Compresses the last chunk and returns the output and what was compressed.
    pub(super) fn finish(mut self) -> std::io::Result<(W, Summary)> {
        self.compress(self.pending.len() - self.primed)?;
        Ok((self.out, self.summary))
    }

    /// Compresses the next `n` bytes of input (whole chunks but for the segment's last) and
    /// keeps the window after them.
    fn compress(&mut self, n: usize) -> std::io::Result<()> {
        if n == 0 {
            return Ok(());
        }
        let (primed, data) = (self.primed, &self.pending[..self.primed + n]);
        let starts: Vec<usize> = (primed..primed + n).step_by(CHUNK).collect();
        let parts: Vec<(Vec<u8>, crc32fast::Hasher)> = starts
            .par_iter()
            .map(|&s| {
                let chunk = &data[s..(s + CHUNK).min(data.len())];
                let mut crc = crc32fast::Hasher::new();
                crc.update(chunk);
                deflate_chunk(&data[s.saturating_sub(WINDOW)..s], chunk).map(|out| (out, crc))
            })
            .collect::<std::io::Result<_>>()?;
        for (out, crc) in &parts {
            self.out.write_all(out)?;
            self.summary.crc.combine(crc);
        }
        let end = primed + n;
        let keep = end.saturating_sub(WINDOW);
        self.pending.drain(..keep);
        self.primed = end - keep;
        Ok(())
    }
}

impl<W: Write> Write for DeflateSegment<W> {
    /// Takes what fits in the batch being filled, and compresses the batch when it is full:
    /// only the window is ever moved.
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let full = self.primed + self.batch * CHUNK;
        let take = (full - self.pending.len()).min(buf.len());
        self.pending.extend_from_slice(&buf[..take]);
        if self.pending.len() == full {
            self.compress(self.batch * CHUNK)?;
        }
        Ok(take)
    }

    /// Flushes what is compressed; the chunk being filled stays until it is whole.
    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// One chunk, raw deflate, primed with `dictionary`, ending in a sync flush.
fn deflate_chunk(dictionary: &[u8], chunk: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut c = Compress::new(Compression::new(LEVEL), false);
    if !dictionary.is_empty() {
        c.set_dictionary(dictionary)
            .map_err(std::io::Error::other)?;
    }
    let mut out = Vec::with_capacity(chunk.len() / 3 + 1024);
    loop {
        if out.len() == out.capacity() {
            out.reserve(out.capacity().max(1024));
        }
        let done = c.total_in() as usize;
        c.compress_vec(&chunk[done..], &mut out, FlushCompress::Sync)
            .map_err(std::io::Error::other)?;
        // The flush is complete when it left output room and took all the input.
        if c.total_in() as usize == chunk.len() && out.len() < out.capacity() {
            return Ok(out);
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use std::io::Read;

    fn inflate(stream: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        flate2::read::DeflateDecoder::new(stream)
            .read_to_end(&mut out)
            .unwrap();
        out
    }

    /// Text much like a model's: repetitive, with numbers that vary.
    fn text(n: usize) -> Vec<u8> {
        let mut t = Vec::new();
        let mut i = 0u64;
        while t.len() < n {
            writeln!(t, "     <vertex x=\"{}\" y=\"{}\"/>", i * 7 % 1013, i % 97).unwrap();
            i += 1;
        }
        t.truncate(n);
        t
    }

    fn compress_in(pieces: &[&[u8]], step: usize) -> (Vec<u8>, Summary) {
        let mut stream = Vec::new();
        let mut all = Summary::default();
        for piece in pieces {
            let mut seg = DeflateSegment::new(&mut stream);
            for part in piece.chunks(step.max(1)) {
                seg.write_all(part).unwrap();
            }
            let (_, s) = seg.finish().unwrap();
            all = all.then(&s);
        }
        stream.extend_from_slice(&END);
        (stream, all)
    }

    #[test]
    fn segments_inflate_to_their_input_the_same_on_any_thread_count() {
        let big = text(9 * CHUNK * 4 + 12_345);
        let cases: Vec<Vec<&[u8]>> = vec![
            vec![],
            vec![b""],
            vec![b"x"],
            vec![&big[..CHUNK - 1], &big[..CHUNK], &big[..CHUNK + 1]],
            vec![b"head", &big, b"", &big[..WINDOW + 3]],
        ];
        for pieces in &cases {
            let joined: Vec<u8> = pieces.concat();
            let mut want = crc32fast::Hasher::new();
            want.update(&joined);
            let mut first = None;
            for threads in [1, 2, 3, 7] {
                for step in [1 << 20, 100_003, 4096] {
                    let (stream, s) = crate::on_threads(threads, || compress_in(pieces, step));
                    assert_eq!(s.len(), joined.len() as u64);
                    assert_eq!(s.crc(), want.clone().finalize());
                    let first = first.get_or_insert_with(|| stream.clone());
                    assert!(*first == stream, "{threads} threads, writes of {step}");
                }
            }
            assert!(inflate(first.as_ref().unwrap()) == joined);
        }
    }

    #[test]
    fn priming_keeps_the_ratio_of_one_stream() {
        let t = text(24 * CHUNK);
        let (ours, _) = compress_in(&[&t], 1 << 20);
        let mut one = flate2::write::DeflateEncoder::new(Vec::new(), Compression::new(LEVEL));
        one.write_all(&t).unwrap();
        let one = one.finish().unwrap();
        // Chunks compressed without the window before them would lose the matches across
        // their starts; primed, the stream is within half a percent of one pass.
        assert!(
            (ours.len() as f64) < 1.005 * one.len() as f64,
            "{} against {}",
            ours.len(),
            one.len()
        );
    }
}
