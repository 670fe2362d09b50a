/*
 * The interpreter: a libpython in the process, and the interpreter initialised, before pythonfmu's export library
 * is loaded (load_real_library, shim_export_library.c, calls ensure_python once per process).
 *
 * pythonfmu's export library does not link libpython; it expects libpython's symbols to be in the process already
 * (true in a Python host, false in a C/C++ host, where dlopen fails with "undefined symbol: _Py_NoneStruct").
 * This file
 *   1. makes a libpython available with RTLD_GLOBAL (so Python's extension modules resolve too), unless the
 *      process already has one;
 *   2. initialises the interpreter with an explicit home (isolated: no PYTHONHOME/PYTHONPATH, no user site,
 *      no signal handlers) unless it is already initialised, and releases the GIL.
 * The interpreter to load is read from resources/python.cfg (lines "libpython=..." and "home=..."), overridable
 * with the environment variables SUPERCAV_FMU_LIBPYTHON and SUPERCAV_FMU_PYTHONHOME.  Here too: where the FMU's
 * folders are (own_directory, resources_directory).
 */
#define _GNU_SOURCE
#include <Python.h>

#include <dlfcn.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#include "shim_internal.h"

/* ---- locating things ------------------------------------------------------------------------------ */
void own_directory(char *out, size_t n)
{
    Dl_info info;
    out[0] = '\0';
    if (dladdr((void *)&own_directory, &info) && info.dli_fname) {
        snprintf(out, n, "%s", info.dli_fname);
        char *slash = strrchr(out, '/');
        if (slash) *slash = '\0';
    }
}

/* <fmu>/resources, from binaries/linux64/<this>.so */
static void resources_directory(char *out, size_t n)
{
    own_directory(out, n);
    strncat(out, "/../../resources", n - strlen(out) - 1);
}

/* the value of "key=" in resources/python.cfg, or of the environment variable env when it is set (env may be
   NULL); a relative path value is taken relative to resources/ */
static void read_config(const char *key, const char *env, char *out, size_t n)
{
    out[0] = '\0';
    const char *e = env ? getenv(env) : NULL;
    if (e && *e) {
        snprintf(out, n, "%s", e);
        return;
    }
    char path[PATH_MAX];
    resources_directory(path, sizeof path);
    strncat(path, "/python.cfg", sizeof path - strlen(path) - 1);
    FILE *f = fopen(path, "r");
    if (!f) return;
    char line[PATH_MAX + 64];
    size_t klen = strlen(key);
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (strncmp(line, key, klen) == 0 && line[klen] == '=') {
            snprintf(out, n, "%s", line + klen + 1);
            break;
        }
    }
    fclose(f);
    if (*out && *out != '/' && strcmp(key, "runtime") != 0 && strcmp(key, "version") != 0 &&
        strcmp(key, "preload") != 0) {
        char relative[PATH_MAX];
        snprintf(relative, sizeof relative, "%s", out);
        resources_directory(path, sizeof path);
        snprintf(out, n, "%s/%s", path, relative);
    }
}

/* ---- the interpreter ------------------------------------------------------------------------------- */
typedef int (*IsInitializedFn)(void);
typedef void (*InitIsolatedConfigFn)(PyConfig *);
typedef PyStatus (*SetBytesStringFn)(PyConfig *, wchar_t **, const char *);
typedef PyStatus (*InitializeFromConfigFn)(const PyConfig *);
typedef void (*ConfigClearFn)(PyConfig *);
typedef int (*StatusExceptionFn)(PyStatus);
typedef PyThreadState *(*SaveThreadFn)(void);

typedef const char *(*GetVersionFn)(void);
typedef void (*PreConfigInitFn)(PyPreConfig *);
typedef PyStatus (*PreInitializeFn)(const PyPreConfig *);
typedef PyStatus (*WideListAppendFn)(PyWideStringList *, const wchar_t *);

/* the runtime: "bundled" (resources/python, needsExecutionTool="false") or "system" (python.cfg's paths) */
static int runtime_is_bundled(void)
{
    char runtime[32];
    read_config("runtime", NULL, runtime, sizeof runtime);
    return strcmp(runtime, "bundled") == 0;
}

int ensure_python(void)
{
    const int bundled = runtime_is_bundled();
    char version[32];
    read_config("version", NULL, version, sizeof version);
    void *scope = RTLD_DEFAULT;
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        char lib[PATH_MAX];
        if (bundled) {
            /* the libraries the bundled extension modules need (zlib), by soname, before Python asks for them */
            char preload[PATH_MAX], resources[PATH_MAX], one[2 * PATH_MAX];
            read_config("preload", NULL, preload, sizeof preload);
            resources_directory(resources, sizeof resources);
            for (char *save = NULL, *tok = strtok_r(preload, ":", &save); tok; tok = strtok_r(NULL, ":", &save)) {
                snprintf(one, sizeof one, "%s/%s", resources, tok);
                if (!dlopen(one, RTLD_NOW | RTLD_GLOBAL)) {
                    snprintf(load_error, sizeof load_error, "cannot load %s from the FMU: %s", one, dlerror());
                    return 0;
                }
            }
            read_config("libpython", NULL, lib, sizeof lib);
        } else {
            read_config("libpython", "SUPERCAV_FMU_LIBPYTHON", lib, sizeof lib);
        }
        if (!*lib) snprintf(lib, sizeof lib, "libpython%d.%d.so.1.0", PY_MAJOR_VERSION, PY_MINOR_VERSION);
        /* RTLD_GLOBAL: the export library and Python's extension modules resolve against it. */
        scope = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
        if (!scope) {
            snprintf(load_error, sizeof load_error,
                     bundled ? "cannot load the FMU's Python runtime %s: %s (the FMU needs Linux x86-64 with glibc; "
                               "rebuild it, or build it with --runtime system for this machine's Python)"
                             : "cannot load the Python library %s: %s (install that Python, point "
                               "SUPERCAV_FMU_LIBPYTHON and SUPERCAV_FMU_PYTHONHOME at another shared build of the "
                               "same version, or rebuild the FMU with the default --runtime bundled)",
                     lib, dlerror());
            return 0;
        }
    }
    IsInitializedFn is_initialized = (IsInitializedFn)dlsym(scope, "Py_IsInitialized");
    if (!is_initialized) {
        snprintf(load_error, sizeof load_error, "no Py_IsInitialized in the Python library");
        return 0;
    }
    /* a Python host, or another FMU did it: use that interpreter, whatever its version (the FMU's Python code
       runs on 3.10 and later); never a second libpython in the process */
    if (is_initialized()) return 1;

    GetVersionFn get_version = (GetVersionFn)dlsym(scope, "Py_GetVersion");
    char expected[40];
    snprintf(expected, sizeof expected, "%s.", *version ? version : "");
    if (*version && get_version && strncmp(get_version(), expected, strlen(expected)) != 0 &&
        strncmp(get_version(), version, strlen(version)) != 0) {
        snprintf(load_error, sizeof load_error,
                 "this process has a Python library %.20s loaded but not started, and the FMU's runtime is Python %s: "
                 "start that interpreter before loading the FMU, or load the FMU in a process without Python",
                 get_version(), version);
        return 0;
    }
    InitIsolatedConfigFn init_config = (InitIsolatedConfigFn)dlsym(scope, "PyConfig_InitIsolatedConfig");
    SetBytesStringFn set_string = (SetBytesStringFn)dlsym(scope, "PyConfig_SetBytesString");
    InitializeFromConfigFn initialize = (InitializeFromConfigFn)dlsym(scope, "Py_InitializeFromConfig");
    ConfigClearFn clear = (ConfigClearFn)dlsym(scope, "PyConfig_Clear");
    StatusExceptionFn is_exception = (StatusExceptionFn)dlsym(scope, "PyStatus_Exception");
    SaveThreadFn save_thread = (SaveThreadFn)dlsym(scope, "PyEval_SaveThread");
    WideListAppendFn list_append = (WideListAppendFn)dlsym(scope, "PyWideStringList_Append");
    if (!init_config || !set_string || !initialize || !clear || !is_exception || !save_thread || !list_append) {
        snprintf(load_error, sizeof load_error, "the Python library lacks the PyConfig API (Python >= 3.8 needed)");
        return 0;
    }
    char home[PATH_MAX];
    read_config("home", bundled ? NULL : "SUPERCAV_FMU_PYTHONHOME", home, sizeof home);

    if (bundled) {
        /* UTF-8 mode: whatever the host's locale, the bundle's UTF-8 codec is the only one start-up needs */
        PreConfigInitFn preconfig_init = (PreConfigInitFn)dlsym(scope, "PyPreConfig_InitIsolatedConfig");
        PreInitializeFn preinitialize = (PreInitializeFn)dlsym(scope, "Py_PreInitialize");
        if (preconfig_init && preinitialize) {
            PyPreConfig preconfig;
            preconfig_init(&preconfig);
            preconfig.utf8_mode = 1;
            PyStatus pre = preinitialize(&preconfig);
            if (is_exception(pre)) {
                snprintf(load_error, sizeof load_error, "Python pre-initialisation failed: %s",
                         pre.err_msg ? pre.err_msg : "unknown error");
                return 0;
            }
        }
    }

    PyConfig config;
    init_config(&config);
    config.site_import = 0;          /* the FMU carries all it imports in resources/ */
    config.install_signal_handlers = 0;
    config.write_bytecode = 0;       /* never write into the FMU's folder */
    PyStatus status = {0};
    if (*home) status = set_string(&config, &config.home, home);
    if (bundled && !is_exception(status)) {
        /* exactly the bundle: the compiled standard library and its extension modules */
        char path[PATH_MAX + 64];
        wchar_t wide[PATH_MAX + 64];
        const char *parts[] = {"%s/lib/python%d%d.zip", "%s/lib/python%d.%d/lib-dynload"};
        for (int i = 0; i < 2 && !is_exception(status); ++i) {
            snprintf(path, sizeof path, parts[i], home, PY_MAJOR_VERSION, PY_MINOR_VERSION);
            mbstowcs(wide, path, sizeof wide / sizeof wide[0]);
            status = list_append(&config.module_search_paths, wide);
        }
        config.module_search_paths_set = 1;
    }
    if (!is_exception(status)) status = initialize(&config);
    clear(&config);
    if (is_exception(status)) {
        snprintf(load_error, sizeof load_error, "Python initialisation failed (home %s): %s",
                 *home ? home : "(default)", status.err_msg ? status.err_msg : "unknown error");
        return 0;
    }
    save_thread(); /* release the GIL: pythonfmu takes it with PyGILState_Ensure on every call */
    return 1;
}
