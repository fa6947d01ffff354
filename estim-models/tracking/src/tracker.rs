//! Trackers: SORT, ByteTrack and OC-SORT, built from the same parts.
