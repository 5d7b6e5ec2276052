# cli/: what every command-line tool of build/bin/ parses and reports alike (header only, the
# standard library only). Libraries never use it: it prints and picks exit codes.
add_library(facecast_cli INTERFACE)
add_library(facecast::cli ALIAS facecast_cli)
target_include_directories(facecast_cli INTERFACE include)
find_package(Threads REQUIRED)
target_link_libraries(facecast_cli INTERFACE Threads::Threads)  # parallel.hpp
