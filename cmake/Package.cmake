# A Debian package of the installed facecast (cpack -G DEB, or ./build.sh package): the tools in
# /usr/bin, the data in /usr/share/facecast. dpkg-shlibdeps names the shared libraries' packages;
# the data the tools read at run time from other packages is named here.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME facecast)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "speech to a talking 3D head at a few kilobits per second (MPEG-4 FBA + Opus)")
set(CPACK_PACKAGE_CONTACT "facecast developers <facecast@localhost>")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION video)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# The recognizer's acoustic model and dictionary, espeak-ng's voices, Mesa's drivers for the
# headless renderer, ffmpeg for --render and the plot's font: read or run at run time, so no
# library names them.
set(CPACK_DEBIAN_PACKAGE_DEPENDS
    "pocketsphinx-en-us, espeak-ng-data, libgl1-mesa-dri, ffmpeg, fonts-dejavu-core")
include(CPack)
