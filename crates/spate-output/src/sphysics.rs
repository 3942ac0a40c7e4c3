//! sphysics
