// Preloaded by `make sanitize` only: dlclose does nothing, so the Vulkan driver and layer that the
// loader unloads at vkDestroyInstance stay mapped until LeakSanitizer runs at exit, and their
// frames keep names there (the suppressions in lsan.supp match them by library name).
extern "C" int dlclose(void*) { return 0; }
