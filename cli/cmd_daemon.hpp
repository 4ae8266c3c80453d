// `regait daemon`: the long-running controller process (docs/daemon.md).
#pragma once

namespace regait::cli {

int cmd_daemon(int argc, char** argv);

}  // namespace regait::cli
