/* version.h - what accumctl --version prints: the project's version (CMake's project VERSION)
 * and the source's git revision (git describe --always --dirty at build time; "unknown" outside
 * a git checkout). Generated into the build tree by firmware/version.cmake. */
#ifndef VERSION_H
#define VERSION_H

extern const char accum_version[];
extern const char accum_revision[];

#endif
