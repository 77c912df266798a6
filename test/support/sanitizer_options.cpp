// Linked into the tests and apps of a -DBAYESMESH_SANITIZE=ON build: the sanitizers' defaults, so that a report
// can never pass for a result. ASan's own exit code is 1, the code of a clean "error: ..." exit that the app
// tests expect for bad input; aborting instead makes every report a crash, which they never accept. The
// environment (ASAN_OPTIONS, UBSAN_OPTIONS) still overrides these.
extern "C" const char *__asan_default_options ()
{
  return "abort_on_error=1:detect_leaks=1:check_initialization_order=1:strict_init_order=1";
}

extern "C" const char *__ubsan_default_options ()
{
  return "abort_on_error=1:halt_on_error=1:print_stacktrace=1";
}

// Leaks of the prebuilt PCL, not of our code: its Poisson reconstruction (a peer in the comparison tests) never
// frees its B-spline dot tables.
extern "C" const char *__lsan_default_suppressions ()
{
  return "leak:pcl::poisson::BSplineData\n";
}
