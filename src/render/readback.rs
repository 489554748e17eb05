//! Texture readback layout: the one place that knows about the row padding of
//! texture-to-buffer copies (`wgpu::COPY_BYTES_PER_ROW_ALIGNMENT`, 256 bytes).

use super::RenderError;

/// Why reading pixels back from the GPU failed.
#[derive(Debug, thiserror::Error)]
pub enum ReadbackError {
    /// Waiting for the GPU to finish the submitted work failed.
    #[error("waiting for the GPU failed")]
    Poll(#[from] wgpu::PollError),
    /// The map request was dropped without an answer.
    #[error("the GPU dropped the buffer map request unanswered")]
    Unanswered(#[from] std::sync::mpsc::RecvError),
    /// The readback buffer could not be mapped.
    #[error("mapping the readback buffer failed")]
    Map(#[from] wgpu::BufferAsyncError),
    /// The mapped buffer could not be viewed.
    #[error("viewing the mapped readback buffer failed")]
    MappedRange(#[from] wgpu::MapRangeError),
    /// The buffer is shorter than its layout.
    #[error("buffer holds {have} bytes, the layout needs {need}")]
    ShortBuffer {
        /// Bytes in the buffer.
        have: usize,
        /// Bytes the layout needs.
        need: usize,
    },
    /// The pixels read do not make an image of the expected size.
    #[error("{width}x{height} image has the wrong byte count ({bytes})")]
    ImageSize {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// Bytes read.
        bytes: usize,
    },
    /// No render target exists to read from.
    #[error("no {0} render target")]
    NoTarget(&'static str),
}

/// Layout of a `width` x `height` texture copied into a buffer with padded rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadbackLayout {
    /// Texels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Bytes per texel (4 for RGBA8).
    pub bytes_per_texel: u32,
    /// Bytes per row in the buffer: `width * bytes_per_texel` rounded up to 256.
    pub padded_bytes_per_row: u32,
}

impl ReadbackLayout {
    /// Layout for a copy of `width` x `height` texels of `bytes_per_texel` bytes each.
    pub fn new(width: u32, height: u32, bytes_per_texel: u32) -> Result<Self, RenderError> {
        let unpadded = width.checked_mul(bytes_per_texel).ok_or_else(|| {
            RenderError::InvalidInput(format!("readback row of {width} texels overflows"))
        })?;
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let padded = unpadded
            .checked_add(align - 1)
            .map(|v| v / align * align)
            .ok_or_else(|| {
                RenderError::InvalidInput(format!("readback row of {width} texels overflows"))
            })?;
        if width == 0 || height == 0 || bytes_per_texel == 0 {
            return Err(RenderError::InvalidInput(format!(
                "readback of {width}x{height} texels of {bytes_per_texel} bytes is empty"
            )));
        }
        Ok(Self {
            width,
            height,
            bytes_per_texel,
            padded_bytes_per_row: padded,
        })
    }

    /// Bytes of one tightly packed row.
    pub fn unpadded_bytes_per_row(&self) -> u32 {
        self.width * self.bytes_per_texel
    }

    /// Size of the buffer the copy needs, in bytes.
    pub fn buffer_size(&self) -> u64 {
        u64::from(self.padded_bytes_per_row) * u64::from(self.height)
    }

    /// The buffer side of a `copy_texture_to_buffer`.
    pub(crate) fn buffer_layout(&self) -> wgpu::TexelCopyBufferLayout {
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(self.padded_bytes_per_row),
            rows_per_image: Some(self.height),
        }
    }

    /// Tightly packed texels of columns `cols` and rows `rows` (sub-ranges of the layout)
    /// from padded buffer contents.
    pub fn unpad_region(
        &self,
        padded: &[u8],
        cols: std::ops::Range<u32>,
        rows: std::ops::Range<u32>,
    ) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::new();
        self.unpad_region_into(padded, cols, rows, &mut out)?;
        Ok(out)
    }

    /// [`Self::unpad_region`] into `out` (cleared first; its memory is reused).
    pub fn unpad_region_into(
        &self,
        padded: &[u8],
        cols: std::ops::Range<u32>,
        rows: std::ops::Range<u32>,
        out: &mut Vec<u8>,
    ) -> Result<(), RenderError> {
        if rows.start > rows.end
            || rows.end > self.height
            || cols.start > cols.end
            || cols.end > self.width
        {
            return Err(RenderError::InvalidInput(format!(
                "region {cols:?} x {rows:?} outside a readback of {} x {} texels",
                self.width, self.height
            )));
        }
        let need = self.buffer_size() as usize;
        if padded.len() < need {
            return Err(ReadbackError::ShortBuffer {
                have: padded.len(),
                need,
            }
            .into());
        }
        let bpt = self.bytes_per_texel as usize;
        let (c0, c1) = (cols.start as usize * bpt, cols.end as usize * bpt);
        let pitch = self.padded_bytes_per_row as usize;
        out.clear();
        out.reserve((c1 - c0) * rows.len());
        for r in rows {
            let start = r as usize * pitch;
            out.extend_from_slice(&padded[start + c0..start + c1]);
        }
        Ok(())
    }

    /// All rows, tightly packed.
    pub fn unpad(&self, padded: &[u8]) -> Result<Vec<u8>, RenderError> {
        self.unpad_region(padded, 0..self.width, 0..self.height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pads_rows_to_256_bytes() {
        let pixy = ReadbackLayout::new(316, 624, 4).unwrap();
        assert_eq!(pixy.unpadded_bytes_per_row(), 1264);
        assert_eq!(pixy.padded_bytes_per_row, 1280);
        assert_eq!(pixy.buffer_size(), 1280 * 624);
        // Already aligned rows are not padded further.
        assert_eq!(
            ReadbackLayout::new(640, 480, 4)
                .unwrap()
                .padded_bytes_per_row,
            2560
        );
        assert_eq!(
            ReadbackLayout::new(1, 1, 4).unwrap().padded_bytes_per_row,
            256
        );
        assert_eq!(
            ReadbackLayout::new(65, 1, 4).unwrap().padded_bytes_per_row,
            512
        );
        assert_eq!(
            ReadbackLayout::new(64, 1, 4).unwrap().padded_bytes_per_row,
            256
        );
    }

    #[test]
    fn unpads_exactly_the_texels() {
        let l = ReadbackLayout::new(3, 4, 4).unwrap();
        let pitch = l.padded_bytes_per_row as usize;
        let mut buf = vec![0xEEu8; l.buffer_size() as usize];
        for r in 0..4usize {
            for b in 0..12usize {
                buf[r * pitch + b] = (r * 12 + b) as u8;
            }
        }
        let out = l.unpad(&buf).unwrap();
        assert_eq!(out, (0..48u8).collect::<Vec<_>>());
        let mid = l.unpad_region(&buf, 0..3, 1..3).unwrap();
        assert_eq!(mid, (12..36u8).collect::<Vec<_>>());
        // Column 1..3 of rows 2..4: bytes 4..12 of each of those rows.
        let sub = l.unpad_region(&buf, 1..3, 2..4).unwrap();
        let want: Vec<u8> = (28..36u8).chain(40..48u8).collect();
        assert_eq!(sub, want);
        // Into a used buffer: its old contents go.
        let mut reused = vec![7u8; 100];
        l.unpad_region_into(&buf, 1..3, 2..4, &mut reused).unwrap();
        assert_eq!(reused, want);
    }

    #[test]
    fn rejects_bad_input() {
        assert!(ReadbackLayout::new(0, 4, 4).is_err());
        assert!(ReadbackLayout::new(u32::MAX, 1, 4).is_err());
        let l = ReadbackLayout::new(3, 4, 4).unwrap();
        assert!(l.unpad(&[0u8; 10]).is_err());
        let full = vec![0u8; l.buffer_size() as usize];
        assert!(l.unpad_region(&full, 0..3, 2..5).is_err());
        assert!(l.unpad_region(&full, 2..4, 0..1).is_err());
    }
}
