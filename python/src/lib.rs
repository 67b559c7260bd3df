//! Python bindings of skysvd (in progress).
