//! Rerun recordings of plans and missions (Figs. 4, 6 and 7).
//!
//! SKELETON: the viz helper owns this module and fills it in.
