//! CccDetector: the CCC damper-fault detector (see the detector issue). Skeleton for now.
