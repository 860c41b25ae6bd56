//! The correlation method (eqs 2.1-2.3), grip motion only.
