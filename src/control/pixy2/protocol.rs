//! The Pixy2 packet protocol's framing, as the Pixy2 host libraries and the firmware's serial
//! code define it (Arduino library TPixy2.h, sendPacket / recvPacket / getSync; firmware
//! serial.cpp, ser_rxCallback / ser_setTx).
//!
//! A packet is little endian: a 16-bit sync word, the type byte, the payload length byte,
//! and for sync [`SYNC_CHECKSUM`] a 16-bit checksum (the plain sum of the payload bytes)
//! before the payload. The host sends its requests with [`SYNC_NO_CHECKSUM`] (the library
//! never adds a checksum); the camera answers every request with [`SYNC_CHECKSUM`]. Bytes
//! before a sync word are skipped, as the firmware's receiver skips them.

/// Sync word of a packet without a checksum (the library's requests), `0xc1ae`.
pub const SYNC_NO_CHECKSUM: u16 = 0xc1ae;
/// Sync word of a packet with a checksum (the camera's replies), `0xc1af`.
pub const SYNC_CHECKSUM: u16 = 0xc1af;
/// Longest payload, bytes (the length is one byte).
pub const MAX_PAYLOAD: usize = 255;

/// Packet types (TPixy2.h, Pixy2Line.h).
pub mod kind {
    /// Reply: a 32-bit result.
    pub const RESPONSE_RESULT: u8 = 0x01;
    /// Request: change the running program (a program name, NUL-padded).
    pub const REQUEST_CHANGE_PROG: u8 = 0x02;
    /// Reply: an 8-bit error code.
    pub const RESPONSE_ERROR: u8 = 0x03;
    /// Request: the frame size of the running program.
    pub const REQUEST_RESOLUTION: u8 = 0x0c;
    /// Reply: frame width and height, 16 bits each.
    pub const RESPONSE_RESOLUTION: u8 = 0x0d;
    /// Request: hardware and firmware version.
    pub const REQUEST_VERSION: u8 = 0x0e;
    /// Reply: the 16-byte version record.
    pub const RESPONSE_VERSION: u8 = 0x0f;
    /// Request: camera brightness.
    pub const REQUEST_BRIGHTNESS: u8 = 0x10;
    /// Request: the two RC-servo positions.
    pub const REQUEST_SERVO: u8 = 0x12;
    /// Request: the RGB LED.
    pub const REQUEST_LED: u8 = 0x14;
    /// Request: the lamp (upper white LEDs, lower RGB white).
    pub const REQUEST_LAMP: u8 = 0x16;
    /// Request: frames per second.
    pub const REQUEST_FPS: u8 = 0x18;
    /// Highest type the camera handles itself; higher types go to the running program.
    pub const REQUEST_NO_PROG_MAX: u8 = 0x1f;
    /// Line request: main or all features, with a feature mask.
    pub const LINE_REQUEST_GET_FEATURES: u8 = 0x30;
    /// Line reply: feature sections.
    pub const LINE_RESPONSE_GET_FEATURES: u8 = 0x31;
    /// Line request: setMode.
    pub const LINE_REQUEST_SET_MODE: u8 = 0x36;
    /// Line request: setVector.
    pub const LINE_REQUEST_SET_VECTOR: u8 = 0x38;
    /// Line request: setNextTurn.
    pub const LINE_REQUEST_SET_NEXT_TURN_ANGLE: u8 = 0x3a;
    /// Line request: setDefaultTurn.
    pub const LINE_REQUEST_SET_DEFAULT_TURN_ANGLE: u8 = 0x3c;
    /// Line request: reverseVector.
    pub const LINE_REQUEST_REVERSE_VECTOR: u8 = 0x3e;
}

/// Error codes of an error reply (firmware serial.h; the library reads them as its
/// `PIXY_RESULT_*` codes).
pub mod error {
    /// General error.
    pub const GENERAL: i8 = -1;
    /// No new frame since the last features request (`PIXY_RESULT_BUSY`).
    pub const BUSY: i8 = -2;
    /// Wrong payload length, unknown program name, or a bad checksum.
    pub const INVALID_REQUEST: i8 = -3;
    /// No handler for this type in the running program.
    pub const TYPE_UNSUPPORTED: i8 = -4;
}

/// One request as received.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// The type byte.
    pub kind: u8,
    /// The payload.
    pub payload: Vec<u8>,
    /// False when the packet carried a checksum that did not match its payload.
    pub checksum_ok: bool,
}

/// Splits a byte stream into packets; bytes outside packets are skipped.
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    buf: Vec<u8>,
}

impl Decoder {
    /// A decoder with nothing buffered.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds received bytes; returns the packets completed by them, in order.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Packet> {
        self.buf.extend_from_slice(bytes);
        let mut out = Vec::new();
        let mut at = 0;
        loop {
            // Find the next sync word.
            let Some(rel) = self.buf[at..].windows(2).position(|w| {
                let s = u16::from_le_bytes([w[0], w[1]]);
                s == SYNC_NO_CHECKSUM || s == SYNC_CHECKSUM
            }) else {
                // Keep a last byte that may start a sync word.
                at = self.buf.len().saturating_sub(1).max(at);
                break;
            };
            at += rel;
            let cs = u16::from_le_bytes([self.buf[at], self.buf[at + 1]]) == SYNC_CHECKSUM;
            let header = if cs { 6 } else { 4 };
            if self.buf.len() < at + header {
                break;
            }
            let kind = self.buf[at + 2];
            let len = usize::from(self.buf[at + 3]);
            if self.buf.len() < at + header + len {
                break;
            }
            let payload = self.buf[at + header..at + header + len].to_vec();
            let checksum_ok = !cs
                || u16::from_le_bytes([self.buf[at + 4], self.buf[at + 5]]) == checksum(&payload);
            out.push(Packet {
                kind,
                payload,
                checksum_ok,
            });
            at += header + len;
        }
        self.buf.drain(..at);
        out
    }
}

/// The 16-bit checksum: the sum of the payload bytes.
pub fn checksum(payload: &[u8]) -> u16 {
    payload
        .iter()
        .fold(0u16, |s, &b| s.wrapping_add(u16::from(b)))
}

/// A reply packet with sync [`SYNC_CHECKSUM`]; a payload over [`MAX_PAYLOAD`] bytes is cut.
pub fn encode(kind: u8, payload: &[u8]) -> Vec<u8> {
    let p = &payload[..payload.len().min(MAX_PAYLOAD)];
    let mut out = Vec::with_capacity(6 + p.len());
    out.extend_from_slice(&SYNC_CHECKSUM.to_le_bytes());
    out.push(kind);
    out.push(p.len() as u8);
    out.extend_from_slice(&checksum(p).to_le_bytes());
    out.extend_from_slice(p);
    out
}

/// A request packet as the library sends it (sync [`SYNC_NO_CHECKSUM`], no checksum).
pub fn encode_request(kind: u8, payload: &[u8]) -> Vec<u8> {
    let p = &payload[..payload.len().min(MAX_PAYLOAD)];
    let mut out = Vec::with_capacity(4 + p.len());
    out.extend_from_slice(&SYNC_NO_CHECKSUM.to_le_bytes());
    out.push(kind);
    out.push(p.len() as u8);
    out.extend_from_slice(p);
    out
}

/// A result reply: type [`kind::RESPONSE_RESULT`], a 32-bit little-endian value.
pub fn result(value: i32) -> Vec<u8> {
    encode(kind::RESPONSE_RESULT, &value.to_le_bytes())
}

/// An error reply: type [`kind::RESPONSE_ERROR`], one byte.
pub fn error_reply(code: i8) -> Vec<u8> {
    encode(kind::RESPONSE_ERROR, &[code as u8])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn requests_are_found_after_garbage_and_across_reads() {
        let mut d = Decoder::new();
        let mut bytes = vec![0x00, 0xc1, 0xae];
        bytes.extend(encode_request(0x30, &[0, 7]));
        let (a, b) = bytes.split_at(5);
        assert!(d.push(a).is_empty());
        let got = d.push(b);
        assert_eq!(
            got,
            [Packet {
                kind: 0x30,
                payload: vec![0, 7],
                checksum_ok: true
            }]
        );
        // A reply decodes too, with its checksum checked.
        let mut r = encode(0x31, &[1, 2, 3]);
        assert_eq!(&r[..6], &[0xaf, 0xc1, 0x31, 3, 6, 0]);
        assert!(d.push(&r)[0].checksum_ok);
        r[4] ^= 1;
        assert!(!d.push(&r)[0].checksum_ok);
    }

    #[test]
    fn result_and_error_replies_have_the_library_lengths() {
        assert_eq!(
            result(-1),
            [0xaf, 0xc1, 1, 4, 0xfc, 0x03, 0xff, 0xff, 0xff, 0xff]
        );
        assert_eq!(error_reply(-2), [0xaf, 0xc1, 3, 1, 0xfe, 0, 0xfe]);
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic_and_keep_the_buffer_small(
            chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..64), 0..16)
        ) {
            let mut d = Decoder::new();
            for c in &chunks {
                for p in d.push(c) {
                    prop_assert!(p.payload.len() <= MAX_PAYLOAD);
                }
                // At most one pending packet (header + 255 bytes) stays buffered.
                prop_assert!(d.buf.len() <= 6 + MAX_PAYLOAD + 64);
            }
        }

        #[test]
        fn any_request_round_trips(kind in any::<u8>(), payload in proptest::collection::vec(any::<u8>(), 0..=255)) {
            let mut d = Decoder::new();
            let got = d.push(&encode_request(kind, &payload));
            prop_assert_eq!(got, vec![Packet { kind, payload: payload.clone(), checksum_ok: true }]);
            let got = d.push(&encode(kind, &payload));
            prop_assert_eq!(got, vec![Packet { kind, payload, checksum_ok: true }]);
        }
    }
}
