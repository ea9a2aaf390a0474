//! The Fig. 5 benchmark (Sec. IV-B).
//!
//! SKELETON: the bench helper owns this module and fills it in.
