//! Interchange formats (under construction by the lead).
