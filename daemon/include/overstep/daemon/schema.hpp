#pragma once
// overstepd.yaml is described with the project's one schema engine (model/schema.hpp); the daemon
// uses its names unqualified.
#include "overstep/model/schema.hpp"
#include "overstep/model/text.hpp"

namespace overstep::daemon {

using model::Key;
using model::Schema;
using model::Section;
using model::typeName;
using model::Value;
using model::valueToYaml;
using model::ValueType;
using model::editDistance;

}  // namespace overstep::daemon
