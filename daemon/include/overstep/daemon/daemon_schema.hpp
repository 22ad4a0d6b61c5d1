#pragma once
// The schema of overstepd.yaml: the daemon's own sections plus every built-in stage's sections.
// A stage declares its section in its own file (a function taking Schema&) and lists it in its
// StageFactory (stages.hpp); overstepdSchema() collects them all.
#include "overstep/daemon/config.hpp"
#include "overstep/daemon/realtime.hpp"
#include "overstep/daemon/schema.hpp"

namespace overstep::web {
struct HttpLimits;
struct HttpOptions;
}  // namespace overstep::web

namespace overstep::daemon {

void addLogSchema(Schema& s);       ///< log.level, log.format
void addHttpSchema(Schema& s);      ///< http.address, http.port, http.limits.*
void addRealtimeSchema(Schema& s);  ///< realtime.mlockall, realtime.control_priority, ...
void addSystemdSchema(Schema& s);   ///< systemd.notify, systemd.watchdog

/// The complete schema of overstepd.yaml.
Schema overstepdSchema();

/// Typed views of the daemon's sections.
web::HttpOptions httpOptions(const Config& c);
web::HttpLimits httpLimits(const Config& c);
RealtimeSettings realtimeSettings(const Config& c);

}  // namespace overstep::daemon
