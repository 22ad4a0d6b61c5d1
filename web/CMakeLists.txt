overstep_module(NAME web DEPENDS model LIBS Boost::headers nlohmann_json::nlohmann_json)
