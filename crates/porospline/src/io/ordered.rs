//! Encoding on the pool, writing in order: the mesh writers' shared loops. Both give the
//! same bytes as encoding in one pass on one thread, on any thread count.

use std::io::Write;

use rayon::prelude::*;

/// Lines per task for the text formats (OBJ lines, 3MF elements): about 1 MB each.
pub(super) const TEXT_CHUNK: usize = 16 * 1024;

/// Encodes `items` on the pool, `chunk` items per task, and writes the chunks to `w` in
/// order. A batch of chunks (4 per thread) is in flight at a time whatever the number of
/// items: the pool encodes the next batch while this thread writes the last, so that the copy
/// into the file overlaps the encoding. `encode` appends a chunk's bytes to its buffer.
pub(super) fn encode_in_order<T: Sync>(
    items: &[T],
    chunk: usize,
    encode: &(dyn Fn(&[T], &mut Vec<u8>) + Sync),
    w: &mut dyn Write,
) -> std::io::Result<()> {
    let chunk = chunk.max(1);
    let batch = 4 * rayon::current_num_threads().max(1);
    let encode_batch = |group: &[T], buffers: &mut Vec<Vec<u8>>| {
        let chunks: Vec<&[T]> = group.chunks(chunk).collect();
        buffers.resize_with(chunks.len(), Vec::new);
        buffers
            .par_iter_mut()
            .zip(chunks.par_iter())
            .for_each(|(b, c)| {
                b.clear();
                encode(c, b);
            });
    };
    let mut groups = items.chunks(chunk * batch);
    let (mut current, mut next) = (Vec::new(), Vec::new());
    if let Some(g) = groups.next() {
        encode_batch(g, &mut current);
    }
    while !current.is_empty() {
        let group = groups.next();
        if group.is_none() {
            next.clear();
        }
        let written = rayon::in_place_scope(|s| {
            if let Some(g) = group {
                let next = &mut next;
                s.spawn(move |_| encode_batch(g, next));
            }
            current.iter().try_for_each(|b| w.write_all(b))
        });
        written?;
        std::mem::swap(&mut current, &mut next);
    }
    Ok(())
}

/// Items per task of [`fixed_records`].
const FIXED_CHUNK: usize = 16 * 1024;

/// The records of `items`, `size` bytes each, into `buf` (cleared first), encoded in
/// parallel: `encode` fills one item's record.
pub(super) fn fixed_records<T: Sync>(
    items: &[T],
    size: usize,
    encode: impl Fn(&T, &mut [u8]) + Sync,
    buf: &mut Vec<u8>,
) {
    buf.clear();
    buf.resize(items.len() * size, 0);
    buf.par_chunks_mut(FIXED_CHUNK * size)
        .zip(items.par_chunks(FIXED_CHUNK))
        .for_each(|(out, c)| {
            for (record, item) in out.chunks_exact_mut(size).zip(c) {
                encode(item, record);
            }
        });
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn chunks_are_written_in_order_on_any_thread_count() {
        // Variable-length records, chunks far smaller than the items and a count that no
        // chunk or batch divides: every chunk boundary and the last short batch are crossed.
        let items: Vec<u64> = (0..100_003u64).map(|i| i * i % 1_000_003).collect();
        let mut one_pass = Vec::new();
        for x in &items {
            writeln!(one_pass, "{x}").unwrap();
        }
        let encode = |c: &[u64], b: &mut Vec<u8>| {
            for x in c {
                writeln!(b, "{x}").unwrap();
            }
        };
        for threads in [1, 2, 3, 7] {
            for chunk in [1, 7, 1000, 200_000] {
                let mut out = Vec::new();
                crate::on_threads(threads, || {
                    encode_in_order(&items, chunk, &encode, &mut out)
                })
                .unwrap();
                assert!(out == one_pass, "{threads} threads, chunks of {chunk}");
            }
        }
        let mut out = Vec::new();
        encode_in_order::<u64>(&[], 5, &encode, &mut out).unwrap();
        assert!(out.is_empty());
    }

    #[test]
    fn fixed_records_are_the_same_on_any_thread_count() {
        let items: Vec<u32> = (0..(3 * FIXED_CHUNK as u32 + 17)).collect();
        let one_pass: Vec<u8> = items
            .iter()
            .flat_map(|x| [(x % 251) as u8, (x * 7 % 253) as u8, 9])
            .collect();
        let encode =
            |x: &u32, r: &mut [u8]| r.copy_from_slice(&[(x % 251) as u8, (x * 7 % 253) as u8, 9]);
        for threads in [1, 2, 5] {
            let mut buf = vec![1, 2, 3];
            crate::on_threads(threads, || fixed_records(&items, 3, encode, &mut buf));
            assert!(buf == one_pass, "{threads} threads");
        }
    }
}
