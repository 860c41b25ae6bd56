//! REST routes, extractors and the one mapping of errors to problem+json.
//! (Skeleton: the server work fills this in.)
