// Temporary: keeps the library non-empty until the module has sources. Delete once it has.
namespace overstep { int control_module_anchor = 0; }
