// build/lidar-denoise: the command line of apps/cli.cpp.

#include "cli.hpp"

int main(int argc, char** argv) { return ldn::apps::run_cli(argc, argv); }
