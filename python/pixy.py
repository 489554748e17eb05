"""A drop-in `pixy` module for pixytrack's simulated Pixy2s (standard library only).

It has the functions and array classes of the Raspberry Pi `pixy` module (the SWIG wrapper
of libpixyusb2): `init`, `change_prog`, `get_frame_width`, `get_frame_height`,
`line_get_main_features`, `line_get_all_features`, `line_get_vectors`,
`line_get_intersections`, `line_get_barcodes`, `set_lamp`, `set_servos`, `ccc_get_blocks`,
and `VectorArray`, `IntersectionArray`, `BarcodeArray`, `BlockArray` whose items have the
`m_x0`, `m_y0`, ... fields. It talks the Pixy2 packet protocol to a camera endpoint of a
`kind = "pixy2"` run, so a script written for the Pi runs against the simulator with only
its imports changed.

Which camera: `init(camera)` with camera 1, 2 or 3 (the endpoint number; the scenario's
`controller.pixy2_cameras` says which sensor each endpoint is), else the environment variable
`PIXY2_CAMERA`, else 1. The endpoint's path comes from `PIXYTRACK_PIXY2_<camera>`, which the
simulator sets; `init(path=...)` names one directly (a socket, or a serial device for the
UART link).

Beyond the Pi module (the Arduino library's calls, same names in snake case):
`line_set_mode`, `line_set_next_turn`, `line_set_default_turn`, `line_set_vector`,
`line_reverse_vector`, `get_fps`, `get_version`, `set_led`, `set_camera_brightness`; and the
class `Pixy2` for programs that use several cameras at once (each instance one camera, with
the same functions as methods).

When the simulator ends the run it closes the endpoint; the next call then ends the program
quietly (SystemExit 0).
"""

__all__ = [
    "init", "change_prog", "get_frame_width", "get_frame_height",
    "line_get_main_features", "line_get_all_features", "line_get_vectors",
    "line_get_intersections", "line_get_barcodes", "line_set_mode", "line_set_next_turn",
    "line_set_default_turn", "line_set_vector", "line_reverse_vector", "set_lamp",
    "set_servos", "set_led", "set_camera_brightness", "get_fps", "get_version",
    "ccc_get_blocks", "Pixy2", "Vector", "IntersectionLine", "Intersection", "Barcode",
    "Block", "VectorArray", "IntersectionArray", "BarcodeArray", "BlockArray",
    "PIXY_RESULT_OK", "PIXY_RESULT_ERROR", "PIXY_RESULT_BUSY", "PIXY_RESULT_CHECKSUM_ERROR",
    "PIXY_RESULT_TIMEOUT", "LINE_VECTOR", "LINE_INTERSECTION", "LINE_BARCODE",
    "LINE_ALL_FEATURES", "LINE_MODE_TURN_DELAYED", "LINE_MODE_MANUAL_SELECT_VECTOR",
    "LINE_MODE_WHITE_LINE", "LINE_FLAG_INVALID", "LINE_FLAG_INTERSECTION_PRESENT",
    "LINE_MAX_INTERSECTION_LINES",
]

import os
import socket
import stat
import struct
import sys

PIXY_RESULT_OK = 0
PIXY_RESULT_ERROR = -1
PIXY_RESULT_BUSY = -2
PIXY_RESULT_CHECKSUM_ERROR = -3
PIXY_RESULT_TIMEOUT = -4

LINE_VECTOR = 0x01
LINE_INTERSECTION = 0x02
LINE_BARCODE = 0x04
LINE_ALL_FEATURES = LINE_VECTOR | LINE_INTERSECTION | LINE_BARCODE
LINE_MODE_TURN_DELAYED = 0x01
LINE_MODE_MANUAL_SELECT_VECTOR = 0x02
LINE_MODE_WHITE_LINE = 0x80
LINE_FLAG_INVALID = 0x02
LINE_FLAG_INTERSECTION_PRESENT = 0x04
LINE_MAX_INTERSECTION_LINES = 6

_SYNC_NO_CHECKSUM = 0xC1AE
_SYNC_CHECKSUM = 0xC1AF
_RESPONSE_RESULT = 0x01
_RESPONSE_ERROR = 0x03
_REQUEST_CHANGE_PROG = 0x02
_REQUEST_RESOLUTION = 0x0C
_RESPONSE_RESOLUTION = 0x0D
_REQUEST_VERSION = 0x0E
_RESPONSE_VERSION = 0x0F
_REQUEST_BRIGHTNESS = 0x10
_REQUEST_SERVO = 0x12
_REQUEST_LED = 0x14
_REQUEST_LAMP = 0x16
_REQUEST_FPS = 0x18
_LINE_REQUEST_GET_FEATURES = 0x30
_LINE_RESPONSE_GET_FEATURES = 0x31
_LINE_REQUEST_SET_MODE = 0x36
_LINE_REQUEST_SET_VECTOR = 0x38
_LINE_REQUEST_SET_NEXT_TURN_ANGLE = 0x3A
_LINE_REQUEST_SET_DEFAULT_TURN_ANGLE = 0x3C
_LINE_REQUEST_REVERSE_VECTOR = 0x3E


class Vector(object):
    """A line feature, grid cells: tail (m_x0, m_y0), head (m_x1, m_y1)."""

    __slots__ = ("m_x0", "m_y0", "m_x1", "m_y1", "m_index", "m_flags")

    def __init__(self):
        self.m_x0 = self.m_y0 = self.m_x1 = self.m_y1 = self.m_index = self.m_flags = 0


class IntersectionLine(object):
    """One branch of an intersection: the line's index and its angle, degrees."""

    __slots__ = ("m_index", "m_reserved", "m_angle")

    def __init__(self):
        self.m_index = self.m_reserved = self.m_angle = 0


class Intersection(object):
    """An intersection at (m_x, m_y) with m_n branches in m_intLines."""

    __slots__ = ("m_x", "m_y", "m_n", "m_reserved", "m_intLines")

    def __init__(self):
        self.m_x = self.m_y = self.m_n = self.m_reserved = 0
        self.m_intLines = [IntersectionLine() for _ in range(LINE_MAX_INTERSECTION_LINES)]

    def getLineIndex(self, i):
        return self.m_intLines[i].m_index

    def getLineAngle(self, i):
        return self.m_intLines[i].m_angle


class Barcode(object):
    """A barcode at (m_x, m_y) with value m_code."""

    __slots__ = ("m_x", "m_y", "m_flags", "m_code")

    def __init__(self):
        self.m_x = self.m_y = self.m_flags = self.m_code = 0


class Block(object):
    """A colour block (the simulator runs no colour program: none are reported)."""

    __slots__ = ("m_signature", "m_x", "m_y", "m_width", "m_height", "m_angle",
                 "m_index", "m_age")

    def __init__(self):
        for k in self.__slots__:
            setattr(self, k, 0)


class _Array(object):
    _item = None

    def __init__(self, n):
        self._items = [self._item() for _ in range(int(n))]

    def __getitem__(self, i):
        return self._items[i]

    def __setitem__(self, i, v):
        self._items[i] = v

    def __len__(self):
        return len(self._items)


class VectorArray(_Array):
    """An array of `n` Vector records, as SWIG's %array_class makes it."""
    _item = Vector


class IntersectionArray(_Array):
    """An array of `n` Intersection records."""
    _item = Intersection


class BarcodeArray(_Array):
    """An array of `n` Barcode records."""
    _item = Barcode


class BlockArray(_Array):
    """An array of `n` Block records."""
    _item = Block


def _closed():
    sys.stderr.write("pixy: the simulator closed the camera link (the run has ended)\n")
    raise SystemExit(0)


class Pixy2(object):
    """One camera: the packet protocol over its endpoint."""

    def __init__(self, camera=None, path=None):
        if camera is None:
            camera = int(os.environ.get("PIXY2_CAMERA", "1"))
        self.camera = camera
        self.path = path or os.environ.get("PIXYTRACK_PIXY2_%d" % camera)
        self._sock = None
        self._fd = None
        self._buf = b""
        self.frameWidth = 0
        self.frameHeight = 0
        self.version = None
        self.vectors = []
        self.intersections = []
        self.barcodes = []

    # -- link ------------------------------------------------------------------------------
    def open(self):
        if not self.path:
            sys.stderr.write("pixy: no endpoint for camera %s (PIXYTRACK_PIXY2_%s is not set)\n"
                             % (self.camera, self.camera))
            return PIXY_RESULT_ERROR
        try:
            if stat.S_ISCHR(os.stat(self.path).st_mode):
                self._fd = os.open(self.path, os.O_RDWR | os.O_NOCTTY)
            else:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                self._sock.connect(self.path)
        except OSError as e:
            sys.stderr.write("pixy: cannot open %s: %s\n" % (self.path, e))
            return PIXY_RESULT_ERROR
        return PIXY_RESULT_OK

    def _write(self, data):
        try:
            if self._sock is not None:
                self._sock.sendall(data)
            else:
                while data:
                    data = data[os.write(self._fd, data):]
        except OSError:
            _closed()

    def _read(self, n):
        while len(self._buf) < n:
            try:
                if self._sock is not None:
                    chunk = self._sock.recv(4096)
                else:
                    chunk = os.read(self._fd, 4096)
            except OSError:
                chunk = b""
            if not chunk:
                _closed()
            self._buf += chunk
        out, self._buf = self._buf[:n], self._buf[n:]
        return out

    def _transact(self, ptype, payload=b""):
        """Sends a request; returns (type, payload) of the reply, or None on a bad checksum."""
        self._write(struct.pack("<HBB", _SYNC_NO_CHECKSUM, ptype, len(payload)) + payload)
        prev = self._read(1)[0]
        while True:
            c = self._read(1)[0]
            sync = prev | (c << 8)
            if sync in (_SYNC_CHECKSUM, _SYNC_NO_CHECKSUM):
                break
            prev = c
        if sync == _SYNC_CHECKSUM:
            rtype, length, cs = struct.unpack("<BBH", self._read(4))
            data = self._read(length)
            if sum(bytearray(data)) & 0xFFFF != cs:
                return None
        else:
            rtype, length = struct.unpack("<BB", self._read(2))
            data = self._read(length)
        return rtype, data

    def _result(self, ptype, payload=b""):
        r = self._transact(ptype, payload)
        if r is None:
            return PIXY_RESULT_CHECKSUM_ERROR
        rtype, data = r
        if rtype == _RESPONSE_RESULT and len(data) == 4:
            return struct.unpack("<i", data)[0]
        if rtype == _RESPONSE_ERROR and len(data) >= 1:
            return struct.unpack("<b", data[:1])[0]
        return PIXY_RESULT_ERROR

    # -- general requests (TPixy2) ---------------------------------------------------------
    def init(self):
        res = self.open()
        if res < 0:
            return res
        if self.get_version() < 0:
            return PIXY_RESULT_ERROR
        self.get_resolution()
        return PIXY_RESULT_OK

    def get_version(self):
        r = self._transact(_REQUEST_VERSION)
        if r is None or r[0] != _RESPONSE_VERSION or len(r[1]) < 16:
            return PIXY_RESULT_ERROR
        hw, major, minor, build = struct.unpack("<HBBH", r[1][:6])
        self.version = {
            "hardware": hw, "firmwareMajor": major, "firmwareMinor": minor,
            "firmwareBuild": build,
            "firmwareType": r[1][6:16].split(b"\0")[0].decode("ascii", "replace"),
        }
        return len(r[1])

    def get_resolution(self):
        r = self._transact(_REQUEST_RESOLUTION, b"\0")
        if r is None or r[0] != _RESPONSE_RESOLUTION or len(r[1]) < 4:
            return PIXY_RESULT_ERROR
        self.frameWidth, self.frameHeight = struct.unpack("<HH", r[1][:4])
        return PIXY_RESULT_OK

    def change_prog(self, name):
        raw = name.encode("ascii")[:32]
        payload = raw + b"\0" * (33 - len(raw))
        res = self._result(_REQUEST_CHANGE_PROG, payload)
        if res > 0:
            self.get_resolution()
            return PIXY_RESULT_OK
        return PIXY_RESULT_ERROR

    def set_lamp(self, upper, lower):
        return self._result(_REQUEST_LAMP, struct.pack("<BB", upper & 0xFF, lower & 0xFF))

    def set_servos(self, s0, s1):
        return self._result(_REQUEST_SERVO, struct.pack("<HH", s0 & 0xFFFF, s1 & 0xFFFF))

    def set_led(self, r, g, b):
        return self._result(_REQUEST_LED, struct.pack("<BBB", r & 0xFF, g & 0xFF, b & 0xFF))

    def set_camera_brightness(self, brightness):
        return self._result(_REQUEST_BRIGHTNESS, struct.pack("<B", brightness & 0xFF))

    def get_fps(self):
        return self._result(_REQUEST_FPS)

    def get_frame_width(self):
        return self.frameWidth

    def get_frame_height(self):
        return self.frameHeight

    # -- line program (Pixy2Line) ----------------------------------------------------------
    def _features(self, kind, features, wait):
        self.vectors, self.intersections, self.barcodes = [], [], []
        while True:
            r = self._transact(_LINE_REQUEST_GET_FEATURES, struct.pack("<BB", kind, features))
            if r is None:
                return PIXY_RESULT_ERROR
            rtype, data = r
            if rtype == _LINE_RESPONSE_GET_FEATURES:
                return self._parse(data)
            if rtype == _RESPONSE_ERROR and data:
                code = struct.unpack("<b", data[:1])[0]
                if code != PIXY_RESULT_BUSY:
                    return code
                if not wait:
                    return PIXY_RESULT_BUSY
            else:
                return PIXY_RESULT_ERROR

    def _parse(self, data):
        res, off = 0, 0
        while off + 2 <= len(data):
            ftype, size = data[off], data[off + 1]
            body = data[off + 2:off + 2 + size]
            off += size + 2
            if ftype == LINE_VECTOR:
                self.vectors = []
                for k in range(0, len(body) - 5, 6):
                    v = Vector()
                    (v.m_x0, v.m_y0, v.m_x1, v.m_y1, v.m_index,
                     v.m_flags) = struct.unpack("<6B", body[k:k + 6])
                    self.vectors.append(v)
                res |= LINE_VECTOR
            elif ftype == LINE_INTERSECTION:
                self.intersections = []
                for k in range(0, len(body) - 27, 28):
                    i = Intersection()
                    i.m_x, i.m_y, i.m_n, i.m_reserved = struct.unpack("<4B", body[k:k + 4])
                    for j in range(LINE_MAX_INTERSECTION_LINES):
                        ln = i.m_intLines[j]
                        ln.m_index, ln.m_reserved, ln.m_angle = struct.unpack(
                            "<BBh", body[k + 4 + 4 * j:k + 8 + 4 * j])
                    self.intersections.append(i)
                res |= LINE_INTERSECTION
            elif ftype == LINE_BARCODE:
                self.barcodes = []
                for k in range(0, len(body) - 3, 4):
                    b = Barcode()
                    b.m_x, b.m_y, b.m_flags, b.m_code = struct.unpack("<4B", body[k:k + 4])
                    self.barcodes.append(b)
                res |= LINE_BARCODE
            else:
                break
        return res

    def line_get_main_features(self, features=LINE_ALL_FEATURES, wait=True):
        return self._features(0, features, wait)

    def line_get_all_features(self, features=LINE_ALL_FEATURES, wait=True):
        return self._features(1, features, wait)

    @staticmethod
    def _copy(src, n, dst):
        n = min(int(n), len(src), len(dst))
        for k in range(n):
            dst[k] = src[k]
        return n

    def line_get_vectors(self, max_vectors, vectors):
        return self._copy(self.vectors, max_vectors, vectors)

    def line_get_intersections(self, max_intersections, intersections):
        return self._copy(self.intersections, max_intersections, intersections)

    def line_get_barcodes(self, max_barcodes, barcodes):
        return self._copy(self.barcodes, max_barcodes, barcodes)

    def line_set_mode(self, mode):
        return self._result(_LINE_REQUEST_SET_MODE, struct.pack("<B", mode & 0xFF))

    def line_set_next_turn(self, angle):
        return self._result(_LINE_REQUEST_SET_NEXT_TURN_ANGLE, struct.pack("<h", int(angle)))

    def line_set_default_turn(self, angle):
        return self._result(_LINE_REQUEST_SET_DEFAULT_TURN_ANGLE,
                            struct.pack("<h", int(angle)))

    def line_set_vector(self, index):
        return self._result(_LINE_REQUEST_SET_VECTOR, struct.pack("<B", index & 0xFF))

    def line_reverse_vector(self):
        return self._result(_LINE_REQUEST_REVERSE_VECTOR)

    def ccc_get_blocks(self, max_blocks, blocks):
        return 0


_default = None


def _cam():
    if _default is None:
        raise RuntimeError("pixy: call pixy.init() first")
    return _default


def init(camera=None, path=None):
    """Opens camera `camera` (1..3; default $PIXY2_CAMERA or 1); 0 on success."""
    global _default
    _default = Pixy2(camera, path)
    return _default.init()


def change_prog(program_name):
    return _cam().change_prog(program_name)


def get_frame_width():
    return _cam().get_frame_width()


def get_frame_height():
    return _cam().get_frame_height()


def line_get_main_features(features=LINE_ALL_FEATURES, wait=True):
    return _cam().line_get_main_features(features, wait)


def line_get_all_features(features=LINE_ALL_FEATURES, wait=True):
    return _cam().line_get_all_features(features, wait)


def line_get_vectors(max_vectors, vectors):
    return _cam().line_get_vectors(max_vectors, vectors)


def line_get_intersections(max_intersections, intersections):
    return _cam().line_get_intersections(max_intersections, intersections)


def line_get_barcodes(max_barcodes, barcodes):
    return _cam().line_get_barcodes(max_barcodes, barcodes)


def line_set_mode(mode):
    return _cam().line_set_mode(mode)


def line_set_next_turn(angle):
    return _cam().line_set_next_turn(angle)


def line_set_default_turn(angle):
    return _cam().line_set_default_turn(angle)


def line_set_vector(index):
    return _cam().line_set_vector(index)


def line_reverse_vector():
    return _cam().line_reverse_vector()


def set_lamp(upper, lower):
    return _cam().set_lamp(upper, lower)


def set_servos(s1_position, s2_position):
    return _cam().set_servos(s1_position, s2_position)


def set_led(r, g, b):
    return _cam().set_led(r, g, b)


def set_camera_brightness(brightness):
    return _cam().set_camera_brightness(brightness)


def get_fps():
    return _cam().get_fps()


def get_version():
    cam = _cam()
    return cam.version if cam.get_version() >= 0 else None


def ccc_get_blocks(max_blocks, blocks):
    return _cam().ccc_get_blocks(max_blocks, blocks)
