//! microvalue export: quantisation and model-blob writing (see issue 6).
#![deny(missing_docs)]
