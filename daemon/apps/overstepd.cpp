// overstepd — the overstep service. Everything lives in the daemon library (daemon.hpp).
#include "overstep/daemon/daemon.hpp"

int main(int argc, char** argv) { return overstep::daemon::overstepdMain(argc, argv); }
