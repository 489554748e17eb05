//! Video frame composition: overview with the three Pixy2 views inset, vectors and caption.
