# Finds every dependency from Debian 12's packages, working around the packaging quirks listed
# in the project's dependency notes. Nothing is downloaded.
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(TBB REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(embree 3 REQUIRED)

# OpenImageIO's CMake config needs openimageio-tools and opencv; pkg-config does not.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
# libpng: plain PNG targets are read without waiting for OpenImageIO (src/image/codec.h).
find_package(PNG REQUIRED)

# lib3mf 1.8 (3MF export), through pkg-config. Its .pc file asks for -lzip: libzip-dev is needed
# though Debian does not make lib3mf-dev depend on it.
pkg_check_modules(LIB3MF REQUIRED IMPORTED_TARGET lib3MF)
# QR codes for the bundled information-encoding scene (the seed's application).
pkg_check_modules(QRENCODE REQUIRED IMPORTED_TARGET libqrencode)

# CGAL is header-only here; keep it inside a few translation units (src/geometry/cgal_*.cpp).
find_package(CGAL REQUIRED)
include(CGAL_TBB_support)

# After CGAL, a plain find_package(OpenMesh) would pick CGAL's find module: ask for the config.
find_package(OpenMesh CONFIG REQUIRED)

# OpenSubdiv: its CMake config names static libraries Debian does not ship; find the shared one.
find_library(OSD_CPU osdCPU REQUIRED)
find_path(OSD_INCLUDE opensubdiv/far/topologyRefiner.h REQUIRED)

# zbar: the tests decode the QR scene's renders with a real decoder.
pkg_check_modules(ZBAR REQUIRED IMPORTED_TARGET zbar)

# OpenCASCADE 7.6 (STEP export): its config file gives the include folder; toolkits link by name.
find_package(OpenCASCADE REQUIRED)
set(CAUSTICA_OCCT_LIBS TKernel TKMath TKG2d TKG3d TKGeomBase TKBRep TKTopAlgo TKGeomAlgo TKPrim
    TKShHealing TKXSBase TKSTEP TKSTEPBase TKSTEPAttr TKSTEP209)
