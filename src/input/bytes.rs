//! A buffered byte reader that reads lines with a length cap, pushes a line
//! back, reads raw binary bodies, and counts its offset: what a strict,
//! resynchronising frame-stream reader needs.

use std::io::{self, BufRead, BufReader, Read};

/// Longest line kept in full; longer lines are cut (the rest is skipped).
pub(crate) const MAX_LINE: usize = 64 * 1024;

/// What [`ByteReader::skip_until`] passed over.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Skipped {
    /// Offset where skipping started.
    pub at: u64,
    /// Bytes skipped.
    pub bytes: u64,
    /// The first skipped line that is not blank, if any.
    pub first: Option<Vec<u8>>,
    /// Whether skipping ran to the end of input.
    pub at_end: bool,
}

impl Skipped {
    /// True when something other than whitespace was skipped.
    pub fn is_garbage(&self) -> bool {
        self.first.is_some()
    }
}

/// Buffered reader over one input stream.
pub(crate) struct ByteReader {
    inner: BufReader<Box<dyn Read + Send>>,
    pending: Option<Vec<u8>>,
    offset: u64,
    line: u64,
    /// The last bytes of the line last read (before its `\n`), also of a
    /// line cut at [`MAX_LINE`]: where a start marker may begin mid-line.
    tail: Vec<u8>,
}

/// Bytes of a line's end kept in [`ByteReader`]'s `tail`.
const TAIL: usize = 8;

impl ByteReader {
    /// Wraps `inner` with a 256 KiB buffer.
    pub(crate) fn new(inner: Box<dyn Read + Send>) -> Self {
        ByteReader {
            inner: BufReader::with_capacity(256 * 1024, inner),
            pending: None,
            offset: 0,
            line: 0,
            tail: Vec::new(),
        }
    }

    /// Byte offset of the next unread byte (a pushed-back line counts as
    /// unread).
    pub(crate) fn offset(&self) -> u64 {
        self.offset - self.pending.as_ref().map_or(0, |l| l.len() as u64 + 1)
    }

    /// 1-based number of the line last returned by [`Self::next_line`].
    pub(crate) fn line_number(&self) -> u64 {
        self.line
    }

    /// Reads the next line into `buf` without its `\n` (and `\r`). Returns
    /// false at end of input. Lines longer than [`MAX_LINE`] are cut there
    /// (the rest of the line is consumed and dropped).
    pub(crate) fn next_line(&mut self, buf: &mut Vec<u8>) -> io::Result<bool> {
        buf.clear();
        self.tail.clear();
        if let Some(l) = self.pending.take() {
            self.tail
                .extend_from_slice(&l[l.len().saturating_sub(TAIL)..]);
            *buf = l;
            self.line += 1;
            return Ok(true);
        }
        let mut any = false;
        loop {
            let chunk = self.inner.fill_buf()?;
            if chunk.is_empty() {
                break;
            }
            any = true;
            let (take, done) = match chunk.iter().position(|&b| b == b'\n') {
                Some(i) => (i + 1, true),
                None => (chunk.len(), false),
            };
            let body = if done {
                &chunk[..take - 1]
            } else {
                &chunk[..take]
            };
            let room = MAX_LINE.saturating_sub(buf.len());
            buf.extend_from_slice(&body[..body.len().min(room)]);
            self.tail
                .extend_from_slice(&body[body.len().saturating_sub(TAIL)..]);
            let extra = self.tail.len().saturating_sub(TAIL);
            self.tail.drain(..extra);
            self.inner.consume(take);
            self.offset += take as u64;
            if done {
                break;
            }
        }
        if !any {
            return Ok(false);
        }
        if buf.last() == Some(&b'\r') {
            buf.pop();
        }
        if self.tail.last() == Some(&b'\r') {
            self.tail.pop();
        }
        self.line += 1;
        Ok(true)
    }

    /// Pushes `line` back so the next [`Self::next_line`] returns it again.
    pub(crate) fn unread_line(&mut self, line: Vec<u8>) {
        debug_assert!(self.pending.is_none());
        self.line -= 1;
        self.pending = Some(line);
    }

    /// Appends up to `n` raw bytes to `out`; returns how many were read
    /// (fewer only at end of input). Must not follow an unread line.
    pub(crate) fn read_bytes(&mut self, n: usize, out: &mut Vec<u8>) -> io::Result<usize> {
        debug_assert!(self.pending.is_none());
        let before = out.len();
        (&mut self.inner).take(n as u64).read_to_end(out)?;
        let got = out.len() - before;
        self.offset += got as u64;
        Ok(got)
    }

    /// Skips input until a line that is `magic`, which is left unread (or
    /// to the end of input). A line that ends in `magic` after other bytes
    /// counts too, as a start that follows binary garbage (or a binary
    /// body) with no line break before it: the bytes before it are
    /// skipped and `magic` is left unread. Says what was skipped.
    pub(crate) fn skip_until(&mut self, magic: &[u8]) -> io::Result<Skipped> {
        let start = self.offset();
        let mut skipped = Skipped {
            at: start,
            ..Skipped::default()
        };
        let mut buf = Vec::new();
        loop {
            let at = self.offset();
            if !self.next_line(&mut buf)? {
                skipped.bytes = self.offset - start;
                skipped.at_end = true;
                return Ok(skipped);
            }
            if buf == magic {
                self.unread_line(std::mem::take(&mut buf));
                skipped.bytes = at - start;
                return Ok(skipped);
            }
            if skipped.first.is_none() && buf.iter().any(|b| !b.is_ascii_whitespace()) {
                skipped.first = Some(buf.clone());
            }
            if self.tail.ends_with(magic) {
                self.unread_line(magic.to_vec());
                skipped.bytes = self.offset() - start;
                return Ok(skipped);
            }
        }
    }

    /// True when only whitespace remains (consumes it).
    pub(crate) fn at_end(&mut self) -> io::Result<bool> {
        if let Some(l) = &self.pending {
            if l.iter().any(|b| !b.is_ascii_whitespace()) {
                return Ok(false);
            }
            self.pending = None;
        }
        loop {
            let chunk = self.inner.fill_buf()?;
            if chunk.is_empty() {
                return Ok(true);
            }
            match chunk.iter().position(|b| !b.is_ascii_whitespace()) {
                Some(i) => {
                    self.inner.consume(i);
                    self.offset += i as u64;
                    return Ok(false);
                }
                None => {
                    let n = chunk.len();
                    self.inner.consume(n);
                    self.offset += n as u64;
                }
            }
        }
    }

    /// The next buffered bytes, without consuming them (at least one byte
    /// unless at end of input). Must not follow an unread line.
    pub(crate) fn peek(&mut self) -> io::Result<&[u8]> {
        debug_assert!(self.pending.is_none());
        self.inner.fill_buf()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reader(s: &'static [u8]) -> ByteReader {
        ByteReader::new(Box::new(s))
    }

    #[test]
    fn lines_unread_offsets() {
        let mut r = reader(b"ab\r\ncd\n\nxyz");
        let mut b = Vec::new();
        assert!(r.next_line(&mut b).unwrap());
        assert_eq!(b, b"ab");
        assert_eq!(r.offset(), 4);
        assert!(r.next_line(&mut b).unwrap());
        r.unread_line(b.clone());
        assert_eq!(r.offset(), 4);
        assert!(r.next_line(&mut b).unwrap());
        assert_eq!(b, b"cd");
        assert!(r.next_line(&mut b).unwrap());
        assert_eq!(b, b"");
        assert!(r.next_line(&mut b).unwrap());
        assert_eq!(b, b"xyz");
        assert!(!r.next_line(&mut b).unwrap());
        assert_eq!(r.line_number(), 4);
    }

    #[test]
    fn skip_until_leaves_start_line() {
        let mut r = reader(b"junk\nmore\nply\nrest\n");
        let s = r.skip_until(b"ply").unwrap();
        assert_eq!(
            (s.bytes, s.first.as_deref(), s.at_end),
            (10, Some(&b"junk"[..]), false)
        );
        let mut b = Vec::new();
        r.next_line(&mut b).unwrap();
        assert_eq!(b, b"ply");
    }

    #[test]
    fn skip_until_finds_a_start_that_follows_garbage_on_its_line() {
        // Binary garbage (a long line with no break) runs into the marker.
        let mut data = vec![0xffu8; MAX_LINE + 100];
        data.extend_from_slice(b"ply\nrest\n");
        let data: &'static [u8] = Box::leak(data.into_boxed_slice());
        let mut r = reader(data);
        let s = r.skip_until(b"ply").unwrap();
        assert_eq!((s.bytes, s.at_end), ((MAX_LINE + 100) as u64, false));
        assert!(s.is_garbage());
        let mut b = Vec::new();
        r.next_line(&mut b).unwrap();
        assert_eq!(b, b"ply");
        r.next_line(&mut b).unwrap();
        assert_eq!(b, b"rest");
        // Without the marker, skipping runs to the end.
        let mut r = reader(b"junk\nno marker here\n");
        assert!(r.skip_until(b"ply").unwrap().at_end);
    }

    #[test]
    fn long_lines_are_capped() {
        let big: &'static [u8] = Box::leak(vec![b'a'; MAX_LINE * 2 + 5].into_boxed_slice());
        let mut r = reader(big);
        let mut b = Vec::new();
        assert!(r.next_line(&mut b).unwrap());
        assert_eq!(b.len(), MAX_LINE);
        assert!(!r.next_line(&mut b).unwrap());
    }
}
