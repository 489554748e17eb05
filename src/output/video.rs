//! Video writers: H.264 MP4 and GIF.
