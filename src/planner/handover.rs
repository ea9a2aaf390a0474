//! Handover rules of EXTEND (placeholder, filled by the extend split).
