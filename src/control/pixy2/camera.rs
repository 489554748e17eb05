//! One simulated Pixy2 behind the packet protocol: what each request answers, from the line
//! features the camera reported in the frame the controller sees.
//!
//! The request handlers follow the firmware's (serial.cpp, ser_packet; progline.cpp,
//! ProgLine::packet and sendLineData; line.cpp, line_getPrimaryFrame and line_getAllFrame):
//! a wrong payload length is an error reply `INVALID_REQUEST`, an unknown type
//! `TYPE_UNSUPPORTED`, and a features request answers `BUSY` when no frame has come since the
//! last features request of either kind (the camera's single new-frame flag). The line
//! setters are passed on to the camera's line program ([`PixyCall`]s, applied before the next
//! frame); their result is the one the line program gives (see [`CameraServer::serve`]).

use super::protocol::{encode, error, error_reply, kind, result, Packet, MAX_PAYLOAD};
use crate::control::PixyCall;
use crate::vision::{Barcode, Features, Intersection, Vector, STATE_VALID};

/// Feature bit / section type: vectors (Pixy2Line.h, LINE_VECTOR).
pub const LINE_VECTOR: u8 = 0x01;
/// Feature bit / section type: intersections (LINE_INTERSECTION).
pub const LINE_INTERSECTION: u8 = 0x02;
/// Feature bit / section type: barcodes (LINE_BARCODE).
pub const LINE_BARCODE: u8 = 0x04;
/// Size of one intersection record, bytes (x, y, n, reserved, six 4-byte branches).
pub const INTERSECTION_BYTES: usize = 28;

/// The programs a Pixy2 runs (the firmware's program table, names matched by prefix as the
/// firmware's exec_getProgIndex does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Program {
    /// `color_connected_components`: no blocks are simulated.
    Ccc,
    /// `line_tracking` (`change_prog("line")`): the simulated line program.
    Line,
    /// `video`.
    Video,
}

impl Program {
    /// The program a name selects: the first whose table name starts with it.
    pub fn by_name(name: &str) -> Option<Self> {
        if name.is_empty() {
            return None;
        }
        [
            ("color_connected_components", Program::Ccc),
            ("line_tracking", Program::Line),
            ("video", Program::Video),
        ]
        .into_iter()
        .find(|(n, _)| n.starts_with(name))
        .map(|(_, p)| p)
    }
}

/// What one request did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Served {
    /// The reply packet's bytes.
    pub reply: Vec<u8>,
    /// The call passed on to the camera's line program, if any.
    pub call: Option<PixyCall>,
    /// Whether the program has to wait for the next frame: a features request answered
    /// `BUSY`. The simulator then advances to the next control tick.
    pub sync: bool,
}

impl Served {
    fn reply(reply: Vec<u8>) -> Self {
        Self {
            reply,
            call: None,
            sync: false,
        }
    }
}

/// The firmware version a simulated camera reports: hardware 0x2201, firmware 3.0.18, type
/// `pixytrack` (so a program can tell the simulator from a camera).
pub const VERSION: (u16, u8, u8, u16, &str) = (0x2201, 3, 0, 18, "pixytrack");

/// One camera's protocol state.
#[derive(Debug, Clone)]
pub struct CameraServer {
    program: Program,
    /// The camera's new-frame flag.
    frame_new: bool,
    last_timestamp: Option<u32>,
    /// The intersection at the main vector's head, reported once in its frame.
    main_intersection: Option<Intersection>,
    /// The barcode newly validated in this frame, reported once (main features).
    main_barcode: Option<Barcode>,
    valid_codes: Vec<u8>,
    /// Whether the sensing model runs the line program that takes API calls (`camera`);
    /// the `geometric` model answers `GENERAL` to them, as its calls fail.
    takes_calls: bool,
    fps: u32,
    servos: [u16; 2],
}

impl CameraServer {
    /// A camera running the line program; `takes_calls`: whether its line program applies
    /// API calls; `fps`: the frame rate it reports.
    pub fn new(takes_calls: bool, fps: u32) -> Self {
        Self {
            program: Program::Line,
            frame_new: false,
            last_timestamp: None,
            main_intersection: None,
            main_barcode: None,
            valid_codes: Vec::new(),
            takes_calls,
            fps,
            servos: [500, 500],
        }
    }

    /// The features the controller sees at this tick: a frame with a new timestamp raises the
    /// new-frame flag.
    pub fn frame(&mut self, f: &Features) {
        if self.last_timestamp == Some(f.timestamp_ms) {
            return;
        }
        self.last_timestamp = Some(f.timestamp_ms);
        self.frame_new = true;
        self.main_intersection = f.main_intersection.clone();
        // Main features report a barcode once, in the frame where it became valid.
        let valid: Vec<u8> = f
            .barcodes
            .iter()
            .filter(|b| b.flags == STATE_VALID)
            .map(|b| b.code)
            .collect();
        self.main_barcode = f
            .barcodes
            .iter()
            .find(|b| b.flags == STATE_VALID && !self.valid_codes.contains(&b.code))
            .map(|b| Barcode { flags: 0, ..*b });
        self.valid_codes = valid;
    }

    /// The running program.
    pub fn program(&self) -> Program {
        self.program
    }

    /// The servo positions last set (0..=1000 each).
    pub fn servos(&self) -> [u16; 2] {
        self.servos
    }

    /// Answers one request against the frame `f` (the one last passed to [`Self::frame`]).
    ///
    /// Line setters answer 0 and pass the call on, except `reverseVector`, which answers
    /// `GENERAL` (-1) while there is no main vector, as the line program's
    /// line_reversePrimary does; with a sensing model that takes no calls every setter
    /// answers `GENERAL`. A packet whose checksum does not match gets `INVALID_REQUEST` (the
    /// firmware drops it; a dropped request would leave the program waiting forever).
    pub fn serve(&mut self, p: &Packet, f: &Features) -> Served {
        if !p.checksum_ok {
            return Served::reply(error_reply(error::INVALID_REQUEST));
        }
        let len = p.payload.len();
        let invalid = || Served::reply(error_reply(error::INVALID_REQUEST));
        match p.kind {
            kind::REQUEST_VERSION => {
                let (hw, major, minor, build, ty) = VERSION;
                let mut v = Vec::with_capacity(16);
                v.extend_from_slice(&hw.to_le_bytes());
                v.push(major);
                v.push(minor);
                v.extend_from_slice(&build.to_le_bytes());
                let mut name = [0u8; 10];
                name[..ty.len()].copy_from_slice(ty.as_bytes());
                v.extend_from_slice(&name);
                Served::reply(encode(kind::RESPONSE_VERSION, &v))
            }
            kind::REQUEST_RESOLUTION if len != 1 => invalid(),
            kind::REQUEST_RESOLUTION => {
                let (w, h) = match self.program {
                    Program::Line => (
                        crate::pixy2::GRID_WIDTH as u16,
                        crate::pixy2::GRID_HEIGHT as u16,
                    ),
                    _ => (
                        crate::pixy2::FRAME_WIDTH as u16,
                        crate::pixy2::FRAME_HEIGHT as u16,
                    ),
                };
                let mut v = w.to_le_bytes().to_vec();
                v.extend_from_slice(&h.to_le_bytes());
                Served::reply(encode(kind::RESPONSE_RESOLUTION, &v))
            }
            kind::REQUEST_CHANGE_PROG => {
                let end = p.payload.iter().position(|&b| b == 0).unwrap_or(len);
                let name = String::from_utf8_lossy(&p.payload[..end]);
                match Program::by_name(&name) {
                    Some(prog) => {
                        self.program = prog;
                        Served::reply(result(1))
                    }
                    None => invalid(),
                }
            }
            kind::REQUEST_BRIGHTNESS if len == 1 => Served::reply(result(0)),
            kind::REQUEST_LED if len == 3 => Served::reply(result(0)),
            kind::REQUEST_SERVO if len == 4 => {
                self.servos = [
                    u16::from_le_bytes([p.payload[0], p.payload[1]]),
                    u16::from_le_bytes([p.payload[2], p.payload[3]]),
                ];
                Served::reply(result(0))
            }
            kind::REQUEST_LAMP if len == 2 => {
                let call = PixyCall::SetLamp(p.payload[0], p.payload[1]);
                self.setter(call, true)
            }
            kind::REQUEST_BRIGHTNESS
            | kind::REQUEST_LED
            | kind::REQUEST_SERVO
            | kind::REQUEST_LAMP => invalid(),
            kind::REQUEST_FPS => Served::reply(result(self.fps as i32)),
            t if t <= kind::REQUEST_NO_PROG_MAX || self.program != Program::Line => {
                Served::reply(error_reply(error::TYPE_UNSUPPORTED))
            }
            kind::LINE_REQUEST_GET_FEATURES if len == 2 => {
                self.features(p.payload[0], p.payload[1], f)
            }
            kind::LINE_REQUEST_SET_MODE if len == 1 => {
                self.setter(PixyCall::SetMode(p.payload[0]), true)
            }
            kind::LINE_REQUEST_SET_VECTOR if len == 1 => {
                self.setter(PixyCall::SetVector(p.payload[0]), true)
            }
            kind::LINE_REQUEST_SET_NEXT_TURN_ANGLE if len == 2 => {
                let a = i16::from_le_bytes([p.payload[0], p.payload[1]]);
                self.setter(PixyCall::SetNextTurn(a), true)
            }
            kind::LINE_REQUEST_SET_DEFAULT_TURN_ANGLE if len == 2 => {
                let a = i16::from_le_bytes([p.payload[0], p.payload[1]]);
                self.setter(PixyCall::SetDefaultTurn(a), true)
            }
            kind::LINE_REQUEST_REVERSE_VECTOR if len == 0 => {
                self.setter(PixyCall::ReverseVector, f.main.is_some())
            }
            kind::LINE_REQUEST_GET_FEATURES
            | kind::LINE_REQUEST_SET_MODE
            | kind::LINE_REQUEST_SET_VECTOR
            | kind::LINE_REQUEST_SET_NEXT_TURN_ANGLE
            | kind::LINE_REQUEST_SET_DEFAULT_TURN_ANGLE
            | kind::LINE_REQUEST_REVERSE_VECTOR => invalid(),
            _ => Served::reply(error_reply(error::TYPE_UNSUPPORTED)),
        }
    }

    fn setter(&self, call: PixyCall, ok: bool) -> Served {
        if !self.takes_calls {
            return Served::reply(error_reply(error::GENERAL));
        }
        if !ok {
            return Served {
                reply: error_reply(error::GENERAL),
                call: Some(call),
                sync: false,
            };
        }
        Served {
            reply: result(0),
            call: Some(call),
            sync: false,
        }
    }

    fn features(&mut self, request: u8, mask: u8, f: &Features) -> Served {
        if !self.frame_new {
            return Served {
                reply: error_reply(error::BUSY),
                call: None,
                sync: true,
            };
        }
        self.frame_new = false;
        let mut out = Vec::new();
        if request == 0 {
            // Main features: the main vector while it is valid, the intersection at its head
            // once, a newly valid barcode once.
            if let Some(v) = &f.main {
                if mask & LINE_VECTOR != 0 {
                    section(&mut out, LINE_VECTOR, &vector_bytes(v));
                }
                if mask & LINE_INTERSECTION != 0 {
                    if let Some(i) = self.main_intersection.take() {
                        section(&mut out, LINE_INTERSECTION, &intersection_bytes(&i));
                    }
                }
            }
            if mask & LINE_BARCODE != 0 {
                if let Some(b) = self.main_barcode.take() {
                    section(&mut out, LINE_BARCODE, &[b.x, b.y, b.flags, b.code]);
                }
            }
        } else {
            // All features: one section per kind, as many records as fit the packet.
            if mask & LINE_VECTOR != 0 {
                let recs: Vec<Vec<u8>> = f.vectors.iter().map(vector_bytes).collect();
                sections_fitting(&mut out, LINE_VECTOR, &recs);
            }
            if mask & LINE_INTERSECTION != 0 {
                let recs: Vec<Vec<u8>> = f.intersections.iter().map(intersection_bytes).collect();
                sections_fitting(&mut out, LINE_INTERSECTION, &recs);
            }
            if mask & LINE_BARCODE != 0 {
                let recs: Vec<Vec<u8>> = f
                    .barcodes
                    .iter()
                    .map(|b| vec![b.x, b.y, b.flags, b.code])
                    .collect();
                sections_fitting(&mut out, LINE_BARCODE, &recs);
            }
        }
        Served::reply(encode(kind::LINE_RESPONSE_GET_FEATURES, &out))
    }
}

fn section(out: &mut Vec<u8>, ty: u8, data: &[u8]) {
    if out.len() + 2 + data.len() <= MAX_PAYLOAD {
        out.push(ty);
        out.push(data.len() as u8);
        out.extend_from_slice(data);
    }
}

/// One section of as many whole records as fit in the packet; none when there are none.
fn sections_fitting(out: &mut Vec<u8>, ty: u8, recs: &[Vec<u8>]) {
    let mut data = Vec::new();
    for r in recs {
        if out.len() + 2 + data.len() + r.len() > MAX_PAYLOAD {
            break;
        }
        data.extend_from_slice(r);
    }
    if !data.is_empty() {
        section(out, ty, &data);
    }
}

/// The 6-byte vector record: x0, y0, x1, y1, index, flags.
pub fn vector_bytes(v: &Vector) -> Vec<u8> {
    vec![v.x0, v.y0, v.x1, v.y1, v.index, v.flags]
}

/// The 28-byte intersection record: x, y, n, 0, then six (index, 0, angle i16) branches,
/// unused ones zero.
pub fn intersection_bytes(i: &Intersection) -> Vec<u8> {
    let mut out = vec![0u8; INTERSECTION_BYTES];
    out[0] = i.x;
    out[1] = i.y;
    let n = i.branches.len().min(6);
    out[2] = n as u8;
    for (k, b) in i.branches.iter().take(6).enumerate() {
        out[4 + 4 * k] = b.index;
        out[6 + 4 * k..8 + 4 * k].copy_from_slice(&b.angle.to_le_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::protocol::{encode_request, Decoder};
    use super::*;
    use crate::vision::Branch;
    use proptest::prelude::*;

    fn features(ts: u32) -> Features {
        Features {
            timestamp_ms: ts,
            main: Some(Vector {
                x0: 40,
                y0: 51,
                x1: 44,
                y1: 3,
                index: 7,
                flags: 0x04,
            }),
            vectors: vec![
                Vector {
                    x0: 40,
                    y0: 51,
                    x1: 44,
                    y1: 3,
                    index: 7,
                    flags: 0,
                },
                Vector {
                    x0: 1,
                    y0: 2,
                    x1: 3,
                    y1: 4,
                    index: 8,
                    flags: 2,
                },
            ],
            intersections: vec![Intersection {
                x: 44,
                y: 3,
                n: 3,
                branches: vec![
                    Branch {
                        index: 7,
                        angle: -180,
                    },
                    Branch { index: 8, angle: 0 },
                    Branch {
                        index: 9,
                        angle: 90,
                    },
                ],
            }],
            main_intersection: None,
            barcodes: vec![Barcode {
                x: 10,
                y: 11,
                flags: STATE_VALID,
                code: 5,
            }],
        }
    }

    /// Sends one request through the framing and returns the decoded reply.
    fn ask(c: &mut CameraServer, f: &Features, ty: u8, payload: &[u8]) -> (Packet, Served) {
        let req = Decoder::new().push(&encode_request(ty, payload)).remove(0);
        let s = c.serve(&req, f);
        let mut reply = Decoder::new().push(&s.reply);
        assert_eq!(reply.len(), 1, "one reply packet");
        assert!(reply[0].checksum_ok);
        assert_eq!(s.reply[..2], [0xaf, 0xc1], "replies carry a checksum");
        (reply.remove(0), s)
    }

    fn result_of(p: &Packet) -> i32 {
        assert_eq!((p.kind, p.payload.len()), (kind::RESPONSE_RESULT, 4));
        i32::from_le_bytes(p.payload[..4].try_into().unwrap())
    }

    fn error_of(p: &Packet) -> i8 {
        assert_eq!((p.kind, p.payload.len()), (kind::RESPONSE_ERROR, 1));
        p.payload[0] as i8
    }

    #[test]
    fn general_requests_round_trip() {
        let f = features(0);
        let mut c = CameraServer::new(true, 60);
        let (r, _) = ask(&mut c, &f, kind::REQUEST_VERSION, &[]);
        assert_eq!((r.kind, r.payload.len()), (kind::RESPONSE_VERSION, 16));
        assert_eq!(&r.payload[..6], &[0x01, 0x22, 3, 0, 18, 0]);
        assert_eq!(&r.payload[6..15], b"pixytrack");
        let (r, _) = ask(&mut c, &f, kind::REQUEST_RESOLUTION, &[0]);
        assert_eq!(
            (r.kind, r.payload.as_slice()),
            (kind::RESPONSE_RESOLUTION, &[79, 0, 52, 0][..])
        );
        let mut name = b"line".to_vec();
        name.resize(33, 0);
        let (r, _) = ask(&mut c, &f, kind::REQUEST_CHANGE_PROG, &name);
        assert_eq!(result_of(&r), 1);
        let (r, _) = ask(&mut c, &f, kind::REQUEST_CHANGE_PROG, b"nope\0");
        assert_eq!(error_of(&r), error::INVALID_REQUEST);
        let (r, s) = ask(&mut c, &f, kind::REQUEST_LAMP, &[1, 0]);
        assert_eq!((result_of(&r), s.call), (0, Some(PixyCall::SetLamp(1, 0))));
        let (r, _) = ask(&mut c, &f, kind::REQUEST_FPS, &[]);
        assert_eq!(result_of(&r), 60);
        let (r, _) = ask(&mut c, &f, kind::REQUEST_SERVO, &[0xe8, 0x03, 0, 0]);
        assert_eq!((result_of(&r), c.servos()), (0, [1000, 0]));
        let (r, _) = ask(&mut c, &f, kind::REQUEST_LED, &[1, 2, 3]);
        assert_eq!(result_of(&r), 0);
        let (r, _) = ask(&mut c, &f, kind::REQUEST_BRIGHTNESS, &[80]);
        assert_eq!(result_of(&r), 0);
        // Wrong lengths, unknown types.
        for (ty, p) in [
            (kind::REQUEST_RESOLUTION, &[][..]),
            (kind::REQUEST_LAMP, &[1][..]),
            (kind::REQUEST_SERVO, &[1, 2, 3][..]),
            (kind::REQUEST_LED, &[1][..]),
            (kind::REQUEST_BRIGHTNESS, &[][..]),
        ] {
            assert_eq!(
                error_of(&ask(&mut c, &f, ty, p).0),
                error::INVALID_REQUEST,
                "{ty:#x}"
            );
        }
        assert_eq!(
            error_of(&ask(&mut c, &f, 0x05, &[]).0),
            error::TYPE_UNSUPPORTED
        );
        assert_eq!(
            error_of(&ask(&mut c, &f, 0x77, &[]).0),
            error::TYPE_UNSUPPORTED
        );
        // A bad checksum.
        let s = c.serve(
            &Packet {
                kind: kind::REQUEST_VERSION,
                payload: vec![],
                checksum_ok: false,
            },
            &f,
        );
        assert_eq!(
            error_of(&Decoder::new().push(&s.reply)[0]),
            error::INVALID_REQUEST
        );
        // Video: the frame size; line requests are not served.
        ask(&mut c, &f, kind::REQUEST_CHANGE_PROG, b"video\0");
        assert_eq!(c.program(), Program::Video);
        let (r, _) = ask(&mut c, &f, kind::REQUEST_RESOLUTION, &[0]);
        assert_eq!(r.payload, [0x3c, 1, 0xd0, 0]);
        c.frame(&f);
        let (r, _) = ask(&mut c, &f, kind::LINE_REQUEST_GET_FEATURES, &[0, 7]);
        assert_eq!(error_of(&r), error::TYPE_UNSUPPORTED);
    }

    #[test]
    fn line_setters_round_trip() {
        let f = features(0);
        let mut c = CameraServer::new(true, 60);
        let cases: [(u8, &[u8], PixyCall); 5] = [
            (
                kind::LINE_REQUEST_SET_MODE,
                &[0x81],
                PixyCall::SetMode(0x81),
            ),
            (kind::LINE_REQUEST_SET_VECTOR, &[7], PixyCall::SetVector(7)),
            (
                kind::LINE_REQUEST_SET_NEXT_TURN_ANGLE,
                &[0xa6, 0xff],
                PixyCall::SetNextTurn(-90),
            ),
            (
                kind::LINE_REQUEST_SET_DEFAULT_TURN_ANGLE,
                &[90, 0],
                PixyCall::SetDefaultTurn(90),
            ),
            (
                kind::LINE_REQUEST_REVERSE_VECTOR,
                &[],
                PixyCall::ReverseVector,
            ),
        ];
        for (ty, p, call) in cases {
            let (r, s) = ask(&mut c, &f, ty, p);
            assert_eq!((result_of(&r), s.call, s.sync), (0, Some(call), false));
            // One byte too many: invalid, nothing passed on.
            let mut long = p.to_vec();
            long.push(0);
            let (r, s) = ask(&mut c, &f, ty, &long);
            assert_eq!((error_of(&r), s.call), (error::INVALID_REQUEST, None));
        }
        // reverseVector without a main vector fails, as the line program's does.
        let mut none = features(0);
        none.main = None;
        let (r, _) = ask(&mut c, &none, kind::LINE_REQUEST_REVERSE_VECTOR, &[]);
        assert_eq!(error_of(&r), error::GENERAL);
        // A sensing model without a line program: every setter fails.
        let mut g = CameraServer::new(false, 60);
        let (r, s) = ask(&mut g, &f, kind::LINE_REQUEST_SET_NEXT_TURN_ANGLE, &[0, 0]);
        assert_eq!((error_of(&r), s.call), (error::GENERAL, None));
    }

    #[test]
    fn features_with_sections_and_busy_within_a_frame() {
        let mut f = features(16);
        f.main_intersection = Some(f.intersections[0].clone());
        let mut c = CameraServer::new(true, 60);
        // No frame yet: busy, and the program must wait for one.
        let (r, s) = ask(&mut c, &f, kind::LINE_REQUEST_GET_FEATURES, &[0, 7]);
        assert_eq!((error_of(&r), s.sync), (error::BUSY, true));
        c.frame(&f);
        let (r, s) = ask(&mut c, &f, kind::LINE_REQUEST_GET_FEATURES, &[0, 7]);
        assert!(!s.sync);
        assert_eq!(r.kind, kind::LINE_RESPONSE_GET_FEATURES);
        let mut want = vec![LINE_VECTOR, 6, 40, 51, 44, 3, 7, 4, LINE_INTERSECTION, 28];
        want.extend(intersection_bytes(&f.intersections[0]));
        want.extend([LINE_BARCODE, 4, 10, 11, 0, 5]);
        assert_eq!(r.payload, want);
        assert_eq!(&want[10..18], &[44, 3, 3, 0, 7, 0, 0x4c, 0xff]);
        // Asked again within the frame: busy (either kind).
        let (r, _) = ask(&mut c, &f, kind::LINE_REQUEST_GET_FEATURES, &[1, 7]);
        assert_eq!(error_of(&r), error::BUSY);
        // Same timestamp again: still the same frame.
        c.frame(&f);
        assert_eq!(
            error_of(&ask(&mut c, &f, kind::LINE_REQUEST_GET_FEATURES, &[0, 7]).0),
            error::BUSY
        );
        // The next frame: all features, masked to vectors and barcodes; the barcode is
        // reported again (all features list every tracked one); main features would not.
        let f2 = features(33);
        c.frame(&f2);
        let (r, _) = ask(
            &mut c,
            &f2,
            kind::LINE_REQUEST_GET_FEATURES,
            &[1, LINE_VECTOR | LINE_BARCODE],
        );
        let mut want = vec![LINE_VECTOR, 12, 40, 51, 44, 3, 7, 0, 1, 2, 3, 4, 8, 2];
        want.extend([LINE_BARCODE, 4, 10, 11, STATE_VALID, 5]);
        assert_eq!(r.payload, want);
        let f3 = features(50);
        c.frame(&f3);
        let (r, _) = ask(&mut c, &f3, kind::LINE_REQUEST_GET_FEATURES, &[0, 7]);
        assert_eq!(
            r.payload,
            [LINE_VECTOR, 6, 40, 51, 44, 3, 7, 4],
            "no second barcode, no stale intersection"
        );
        // No main vector: an empty reply (result 0 in the library).
        let mut f4 = features(66);
        f4.main = None;
        f4.barcodes.clear();
        c.frame(&f4);
        let (r, _) = ask(&mut c, &f4, kind::LINE_REQUEST_GET_FEATURES, &[0, 7]);
        assert!(r.payload.is_empty());
        // Wrong length.
        c.frame(&features(83));
        assert_eq!(
            error_of(&ask(&mut c, &f4, kind::LINE_REQUEST_GET_FEATURES, &[0]).0),
            error::INVALID_REQUEST
        );
    }

    #[test]
    fn all_features_fit_one_packet() {
        let mut f = features(16);
        f.intersections = vec![f.intersections[0].clone(); 20];
        let mut c = CameraServer::new(true, 60);
        c.frame(&f);
        let (r, _) = ask(&mut c, &f, kind::LINE_REQUEST_GET_FEATURES, &[1, 7]);
        assert!(r.payload.len() <= MAX_PAYLOAD);
        // Vectors (2 + 12), then as many whole intersections as fit: (255 - 14 - 2) / 28 = 8.
        assert_eq!(r.payload[14..16], [LINE_INTERSECTION, 8 * 28]);
    }

    proptest! {
        #[test]
        fn any_packet_gets_one_well_formed_reply(kind in any::<u8>(), payload in proptest::collection::vec(any::<u8>(), 0..40), ok in any::<bool>()) {
            let f = features(16);
            let mut c = CameraServer::new(true, 60);
            c.frame(&f);
            let s = c.serve(&Packet { kind, payload, checksum_ok: ok }, &f);
            let r = Decoder::new().push(&s.reply);
            prop_assert_eq!(r.len(), 1);
            prop_assert!(r[0].checksum_ok);
        }
    }
}
