// Default AddressSanitizer options for the test executables of the sanitizer build, so that
// `ctest --test-dir build-asan` works without build.sh's environment (ASAN_OPTIONS still
// overrides them). intercept_tls_get_addr=0: Mesa keeps its GL dispatch in dynamic TLS, and GCC
// 12's LeakSanitizer misreads glibc 2.36's dynamic TLS vector once a process has made a few GL
// contexts ("Tracer caught signal 11" at exit, after every test passed).
extern "C" const char* __asan_default_options() { return "intercept_tls_get_addr=0"; }
