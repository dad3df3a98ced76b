#version 430 core
// CaptureActivePixels (thesis 3.3.2): one vertex per block of uRunLimit source pixels of a row,
// from gl_VertexID alone (no vertex buffer); the geometry shader scans the block.
out int vBlock;
void main() { vBlock = gl_VertexID; }
