//! C API of the skysvd runtime (in progress).
