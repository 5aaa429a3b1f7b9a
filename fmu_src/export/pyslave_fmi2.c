/*
 * FMI 2.0 co-simulation entry points that drive a pythonfmu-style Python slave (a subclass of
 * pythonfmu.Fmi2Slave) living in the FMU's resources/ folder.
 *
 * This library replaces pythonfmu 0.7.0's binaries/linux64/<model>.so in the FMUs build_fmu.py makes. That
 * binary (PySlaveInstance.cpp) has reference-counting bugs that crash the host (docs/fmu.md, "Why the FMU
 * carries its own binary"): on any Python exception it releases the instance, its log queue and the shared
 * slave class without clearing its pointers, and fmi2FreeInstance releases them a second time; its
 * findClass releases a borrowed reference to the slave module's dictionary at every fmi2Instantiate; and any
 * exception becomes fmi2Fatal. Written from the FMI 2.0 standard; the Python side of the contract is
 * pythonfmu's Fmi2Slave API (set_real, get_real, do_step, _get_fmu_state, ...).
 *
 * Rules this file keeps:
 *  - every Python reference it holds is owned, released exactly once, and the pointer cleared (Py_CLEAR);
 *  - every entry point takes the GIL with PyGILState_Ensure and gives it back before returning;
 *  - a Python exception never escapes: it becomes a status. An exception carrying an integer attribute
 *    `fmi_status` (1 warning, 2 discard, 3 error) gives that status and its text is logged as is (the
 *    caller's mistake); any other exception gives fmi2Error and its traceback is logged (a bug). fmi2Fatal
 *    is never returned: no instance can corrupt another one;
 *  - a method's return value None means fmi2OK, an int is a status (clamped to OK..Error); for do_step
 *    True/False mean fmi2OK/fmi2Discard, as in pythonfmu;
 *  - NULL components, NULL arrays and calls after a failed instantiation return fmi2Error, never crash;
 *  - no static constructors or destructors and no Py_Finalize: the interpreter outlives the library, so
 *    unloading the library (dlclose) or leaving the process runs no Python code at all. When the host has
 *    no running interpreter (a C master that preloaded libpython), the first fmi2Instantiate starts one and
 *    it stays until the process exits.
 *
 * Build (build_fmu.py does this): gcc -O2 -shared -fPIC -fvisibility=hidden -I<python include> this.c
 * The library does not link libpython: the host process provides the Python symbols.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ FMI 2.0 types (the standard's ABI) */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

/* ------------------------------------------------------------------ instance and state records */
#define COMP_MAGIC 0x4f525331u   /* "ORS1": a live component */
#define STATE_MAGIC 0x4f525353u  /* "ORSS": a live FMU state */
#define MAX_CATEGORIES 16

typedef struct {
    unsigned magic;
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
    int n_categories;               /* 0: every category when logging is on */
    char *categories[MAX_CATEGORIES];
    PyObject *cls;                  /* the slave class (owned) */
    PyObject *kwargs;               /* constructor keywords, kept for fmi2Reset (owned) */
    PyObject *slave;                /* the slave instance (owned) */
    PyObject *queue;                /* its log queue, a list of LogMsg (owned) */
    PyObject *m_set_real, *m_get_real, *m_do_step;   /* cached bound methods of the hot path (owned) */
    PyObject *strings;              /* bytes objects behind the last fmi2GetString values (owned) */
    double last_time;               /* end of the last successful step */
    int last_step_status;
    int terminated;
} Comp;

typedef struct {
    unsigned magic;
    PyObject *obj;                  /* what the slave's _get_fmu_state returned (owned) */
    PyObject *bytes;                /* its serialization, cached between the size and serialize calls */
} State;

static pthread_mutex_t init_lock = PTHREAD_MUTEX_INITIALIZER;

/* ------------------------------------------------------------------ logging */
static int category_enabled(const Comp *c, const char *category)
{
    int i;
    if (!c->logging_on) return 0;
    if (c->n_categories == 0) return 1;
    for (i = 0; i < c->n_categories; i++) {
        if (strcmp(c->categories[i], "logAll") == 0) return 1;
        if (category && strcmp(c->categories[i], category) == 0) return 1;
    }
    return 0;
}

/* The FMI logger takes a printf format: pass every message through "%s"-safe escaping. */
static void emit(const Comp *c, fmi2Status status, const char *category, const char *message)
{
    size_t n, i, j, extra = 0;
    char *buf;
    if (!c->cb.logger || !category_enabled(c, category)) return;
    n = strlen(message);
    for (i = 0; i < n; i++) extra += message[i] == '%';
    buf = (char *)malloc(n + extra + 1);
    if (!buf) return;
    for (i = 0, j = 0; i < n; i++) {
        buf[j++] = message[i];
        if (message[i] == '%') buf[j++] = '%';
    }
    buf[j] = 0;
    c->cb.logger(c->cb.componentEnvironment, c->name ? c->name : "", status, category ? category : "logAll", buf);
    free(buf);
}

static const char *status_category(fmi2Status s)
{
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* where + ": " + text (any length) */
static void emit_text(const Comp *c, fmi2Status status, const char *where, const char *sep, const char *text)
{
    size_t n = strlen(where) + strlen(sep) + strlen(text) + 1;
    char *buf = (char *)malloc(n);
    if (!buf) return;
    snprintf(buf, n, "%s%s%s", where, sep, text);
    emit(c, status, status_category(status), buf);
    free(buf);
}

static void logf_(const Comp *c, fmi2Status status, const char *fmt, ...)
{
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(c, status, status_category(status), buf);
}

/* UTF-8 text of str(obj), or NULL; returns a new bytes object in *keep that owns the text. */
static const char *text_of(PyObject *obj, PyObject **keep)
{
    PyObject *s, *b;
    *keep = NULL;
    if (!obj) return NULL;
    s = PyObject_Str(obj);
    if (!s) { PyErr_Clear(); return NULL; }
    b = PyUnicode_AsEncodedString(s, "utf-8", "replace");
    Py_DECREF(s);
    if (!b) { PyErr_Clear(); return NULL; }
    *keep = b;
    return PyBytes_AS_STRING(b);
}

/* Forward the slave's queued messages (pythonfmu LogMsg objects: status, category, msg) and empty the queue. */
static void drain_log(Comp *c)
{
    Py_ssize_t i, n;
    if (!c->queue || !PyList_Check(c->queue)) return;
    n = PyList_GET_SIZE(c->queue);
    if (n == 0) return;
    for (i = 0; i < n; i++) {
        PyObject *m = PyList_GET_ITEM(c->queue, i);   /* borrowed; the list is not changed meanwhile */
        PyObject *st = PyObject_GetAttrString(m, "status");
        PyObject *cat = PyObject_GetAttrString(m, "category");
        PyObject *msg = PyObject_GetAttrString(m, "msg");
        PyObject *kc = NULL, *km = NULL;
        long s = st ? PyLong_AsLong(st) : 0;
        const char *cs, *ms;
        if (PyErr_Occurred()) { PyErr_Clear(); s = fmi2Error; }
        if (s < 0 || s > fmi2Pending) s = fmi2Error;
        cs = (cat && cat != Py_None) ? text_of(cat, &kc) : NULL;
        ms = msg ? text_of(msg, &km) : NULL;
        emit(c, (fmi2Status)s, cs ? cs : status_category((fmi2Status)s), ms ? ms : "(unreadable log message)");
        Py_XDECREF(kc); Py_XDECREF(km);
        Py_XDECREF(st); Py_XDECREF(cat); Py_XDECREF(msg);
    }
    if (PyList_SetSlice(c->queue, 0, n, NULL) != 0) PyErr_Clear();
}

/* The pending Python exception as a status; its message (or traceback) is logged and the error cleared. */
static fmi2Status status_from_exception(Comp *c, const char *where)
{
    PyObject *type, *value, *tb, *attr, *keep = NULL;
    fmi2Status status = fmi2Error;
    const char *text;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    if (tb && value) PyException_SetTraceback(value, tb);
    attr = value ? PyObject_GetAttrString(value, "fmi_status") : NULL;
    if (attr && PyLong_Check(attr)) {
        long s = PyLong_AsLong(attr);
        status = (s >= fmi2Warning && s <= fmi2Error) ? (fmi2Status)s : fmi2Error;
        text = text_of(value, &keep);
        drain_log(c);
        emit_text(c, status, where, ": ", text ? text : "(no message)");
    } else {
        PyObject *mod, *lines = NULL, *joined = NULL, *sep;
        PyErr_Clear();
        mod = PyImport_ImportModule("traceback");
        if (mod) {
            lines = PyObject_CallMethod(mod, "format_exception", "OOO", type ? type : Py_None,
                                        value ? value : Py_None, tb ? tb : Py_None);
            Py_DECREF(mod);
        }
        if (lines) {
            sep = PyUnicode_FromString("");
            if (sep) { joined = PyUnicode_Join(sep, lines); Py_DECREF(sep); }
            Py_DECREF(lines);
        }
        if (!joined) PyErr_Clear();
        text = text_of(joined ? joined : value, &keep);
        Py_XDECREF(joined);
        drain_log(c);
        emit_text(c, fmi2Error, where, ": unexpected Python exception (a bug in the FMU):\n",
                  text ? text : "(no message)");
    }
    Py_XDECREF(attr);
    Py_XDECREF(keep);
    Py_XDECREF(type); Py_XDECREF(value); Py_XDECREF(tb);
    PyErr_Clear();
    return status;
}

/* Status of a slave call: result NULL -> from the exception; None -> OK; int -> that status. Steals result. */
static fmi2Status finish(Comp *c, PyObject *result, const char *where)
{
    fmi2Status s = fmi2OK;
    if (!result) return status_from_exception(c, where);
    if (result == Py_True) s = fmi2OK;
    else if (result == Py_False) s = fmi2Discard;
    else if (PyLong_Check(result)) {
        long v = PyLong_AsLong(result);
        if (PyErr_Occurred()) { PyErr_Clear(); v = fmi2Error; }
        s = (v >= fmi2OK && v <= fmi2Error) ? (fmi2Status)v : fmi2Error;
    }
    Py_DECREF(result);
    drain_log(c);
    return s;
}

/* ------------------------------------------------------------------ component helpers */
static Comp *comp_of(fmi2Component p)
{
    Comp *c = (Comp *)p;
    return (c && c->magic == COMP_MAGIC && c->slave) ? c : NULL;
}

static void release_slave(Comp *c)
{
    Py_CLEAR(c->m_set_real);
    Py_CLEAR(c->m_get_real);
    Py_CLEAR(c->m_do_step);
    Py_CLEAR(c->queue);
    Py_CLEAR(c->slave);
}

/* (Re)create the slave instance from c->cls and c->kwargs; 0 on success (else the exception is logged). */
static int create_slave(Comp *c, const char *where)
{
    PyObject *args = PyTuple_New(0), *slave, *queue;
    if (!args) { status_from_exception(c, where); return -1; }
    slave = PyObject_Call(c->cls, args, c->kwargs);
    Py_DECREF(args);
    if (!slave) { status_from_exception(c, where); return -1; }
    queue = PyObject_GetAttrString(slave, "log_queue");
    if (!queue || !PyList_Check(queue)) {
        Py_XDECREF(queue);
        PyErr_Clear();
        queue = PyObject_CallMethod(slave, "_get_log_queue", NULL);
        if (!queue || !PyList_Check(queue)) {
            Py_XDECREF(queue);
            Py_DECREF(slave);
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "the slave has no log queue (a list)");
            status_from_exception(c, where);
            return -1;
        }
    }
    release_slave(c);
    c->slave = slave;
    c->queue = queue;
    c->m_set_real = PyObject_GetAttrString(slave, "set_real");
    c->m_get_real = PyObject_GetAttrString(slave, "get_real");
    c->m_do_step = PyObject_GetAttrString(slave, "do_step");
    if (!c->m_set_real || !c->m_get_real || !c->m_do_step) {
        status_from_exception(c, where);
        release_slave(c);
        return -1;
    }
    drain_log(c);
    return 0;
}

static void free_comp(Comp *c)
{
    int i;
    if (!c) return;
    for (i = 0; i < c->n_categories; i++) free(c->categories[i]);
    c->n_categories = 0;
    free(c->name);
    c->magic = 0;
    free(c);
}

/* Resource folder from the fmuResourceLocation URI: file:///a/b%20c/ -> /a/b c */
static char *resource_path(const char *uri)
{
    const char *p = uri;
    char *out, *q;
    size_t n;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    n = strlen(p);
    out = (char *)malloc(n + 1);
    if (!out) return NULL;
    for (q = out; *p; p++) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            char *end;
            long v = strtol(hex, &end, 16);
            if (*end == 0) { *q++ = (char)v; p += 2; continue; }
        }
        *q++ = *p;
    }
    while (q > out + 1 && q[-1] == '/') q--;
    *q = 0;
    return out;
}

/* First line of <dir>/<file>, stripped; NULL if unreadable. */
static char *first_line(const char *dir, const char *file)
{
    char path[4096], line[512];
    FILE *f;
    size_t n;
    snprintf(path, sizeof path, "%s/%s", dir, file);
    f = fopen(path, "r");
    if (!f) return NULL;
    if (!fgets(line, sizeof line, f)) { fclose(f); return NULL; }
    fclose(f);
    n = strlen(line);
    while (n && (line[n - 1] == '\n' || line[n - 1] == '\r' || line[n - 1] == ' ')) line[--n] = 0;
    return n ? strdup(line) : NULL;
}

/* The Fmi2Slave subclass defined in `module` (named by resources/slaveclass.txt if present); new reference. */
static PyObject *find_slave_class(Comp *c, PyObject *module, const char *modname, const char *clsname)
{
    PyObject *base_mod, *base, *dict, *key, *value, *found = NULL;
    Py_ssize_t pos = 0;
    if (clsname) return PyObject_GetAttrString(module, clsname);
    base_mod = PyImport_ImportModule("pythonfmu.fmi2slave");
    if (!base_mod) return NULL;
    base = PyObject_GetAttrString(base_mod, "Fmi2Slave");
    Py_DECREF(base_mod);
    if (!base) return NULL;
    dict = PyModule_GetDict(module);   /* borrowed */
    while (dict && PyDict_Next(dict, &pos, &key, &value)) {
        PyObject *owner;
        int ok;
        if (!PyType_Check(value) || value == base) continue;
        ok = PyObject_IsSubclass(value, base);
        if (ok != 1) { PyErr_Clear(); continue; }
        owner = PyObject_GetAttrString(value, "__module__");
        if (owner && PyUnicode_Check(owner) && PyUnicode_CompareWithASCIIString(owner, modname) == 0) {
            Py_XDECREF(found);
            Py_INCREF(value);
            found = value;
        }
        Py_XDECREF(owner);
        PyErr_Clear();
    }
    Py_DECREF(base);
    if (!found) PyErr_Format(PyExc_LookupError, "no subclass of pythonfmu.Fmi2Slave in module %s", modname);
    (void)c;
    return found;
}

static void ensure_python(void)
{
    pthread_mutex_lock(&init_lock);
    if (!Py_IsInitialized()) {
        Py_InitializeEx(0);
        PyEval_SaveThread();   /* release the GIL: every entry point takes it with PyGILState_Ensure */
    }
    pthread_mutex_unlock(&init_lock);
}

/* ================================================================== FMI 2.0 functions */
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

/* Kept for hosts written against pythonfmu's binary; the interpreter is never finalized by this library. */
EXPORT void finalizePythonInterpreter(void) {}

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Comp *c = (Comp *)calloc(1, sizeof(Comp));
    char *resources = NULL, *modname = NULL, *clsname = NULL, *guid = NULL;
    PyGILState_STATE g;
    PyObject *sys_path = NULL, *entry = NULL, *module = NULL;
    int ok = 0;
    (void)visible;
    if (!c) return NULL;
    c->magic = COMP_MAGIC;
    c->name = strdup(instanceName ? instanceName : "");
    if (functions) c->cb = *functions;
    c->logging_on = loggingOn != fmi2False;
    c->last_time = 0.0;
    if (fmuType != fmi2CoSimulation) {
        logf_(c, fmi2Error, "fmi2Instantiate: this FMU supports co-simulation only (fmuType = %d)", (int)fmuType);
        free_comp(c);
        return NULL;
    }
    if (!fmuResourceLocation || !*fmuResourceLocation) {
        logf_(c, fmi2Error, "fmi2Instantiate: fmuResourceLocation is missing");
        free_comp(c);
        return NULL;
    }
    resources = resource_path(fmuResourceLocation);
    modname = resources ? first_line(resources, "slavemodule.txt") : NULL;
    if (!modname) {
        logf_(c, fmi2Error, "fmi2Instantiate: cannot read slavemodule.txt in the resources folder %s",
              resources ? resources : fmuResourceLocation);
        free(resources);
        free_comp(c);
        return NULL;
    }
    clsname = first_line(resources, "slaveclass.txt");
    guid = first_line(resources, "guid.txt");
    if (guid && fmuGUID && strcmp(guid, fmuGUID) != 0) {
        logf_(c, fmi2Error, "fmi2Instantiate: GUID %s does not match this FMU's GUID %s", fmuGUID, guid);
        free(resources); free(modname); free(clsname); free(guid);
        free_comp(c);
        return NULL;
    }

    ensure_python();
    g = PyGILState_Ensure();
    do {
        int have;
        sys_path = PySys_GetObject("path");   /* borrowed */
        entry = PyUnicode_DecodeFSDefault(resources);
        if (!sys_path || !PyList_Check(sys_path) || !entry) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_RuntimeError, "sys.path is not a list");
            status_from_exception(c, "fmi2Instantiate (sys.path)");
            break;
        }
        have = PySequence_Contains(sys_path, entry);
        if (have == 0 && PyList_Insert(sys_path, 0, entry) != 0) have = -1;
        if (have < 0) { status_from_exception(c, "fmi2Instantiate (sys.path)"); break; }
        module = PyImport_ImportModule(modname);
        if (!module) { status_from_exception(c, "fmi2Instantiate (import of the slave module)"); break; }
        c->cls = find_slave_class(c, module, modname, clsname);
        if (!c->cls) { status_from_exception(c, "fmi2Instantiate (slave class)"); break; }
        c->kwargs = Py_BuildValue("{s:s,s:N,s:O}", "instance_name", c->name, "resources",
                                  PyUnicode_DecodeFSDefault(resources), "visible",
                                  visible ? Py_True : Py_False);
        if (!c->kwargs) { status_from_exception(c, "fmi2Instantiate"); break; }
        if (create_slave(c, "fmi2Instantiate (slave constructor)") != 0) break;
        c->strings = PyList_New(0);
        if (!c->strings) { status_from_exception(c, "fmi2Instantiate"); break; }
        ok = 1;
    } while (0);
    Py_XDECREF(entry);
    Py_XDECREF(module);
    if (!ok) {
        release_slave(c);
        Py_CLEAR(c->cls);
        Py_CLEAR(c->kwargs);
        Py_CLEAR(c->strings);
    }
    PyGILState_Release(g);
    free(resources); free(modname); free(clsname); free(guid);
    if (!ok) { free_comp(c); return NULL; }
    return c;
}

EXPORT void fmi2FreeInstance(fmi2Component p)
{
    Comp *c = (Comp *)p;
    if (!c || c->magic != COMP_MAGIC) return;
    if (Py_IsInitialized()) {
        PyGILState_STATE g = PyGILState_Ensure();
        release_slave(c);
        Py_CLEAR(c->cls);
        Py_CLEAR(c->kwargs);
        Py_CLEAR(c->strings);
        PyGILState_Release(g);
    }   /* else the interpreter is gone (host exit): nothing to release */
    free_comp(c);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component p, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    Comp *c = comp_of(p);
    size_t i;
    if (!c) return fmi2Error;
    for (i = 0; i < (size_t)c->n_categories; i++) free(c->categories[i]);
    c->n_categories = 0;
    c->logging_on = loggingOn != fmi2False;
    if (nCategories > 0 && !categories) return fmi2Error;
    for (i = 0; i < nCategories && c->n_categories < MAX_CATEGORIES; i++)
        if (categories[i]) c->categories[c->n_categories++] = strdup(categories[i]);
    return fmi2OK;
}

/* Call slave.<method>(*args) with the GIL held; `fmt` as for Py_BuildValue (a tuple) or NULL. */
static fmi2Status call_method(fmi2Component p, const char *method, const char *where, const char *fmt, ...)
{
    Comp *c = comp_of(p);
    PyGILState_STATE g;
    PyObject *fn, *args = NULL, *res = NULL;
    fmi2Status s;
    va_list ap;
    if (!c) return fmi2Error;
    g = PyGILState_Ensure();
    fn = PyObject_GetAttrString(c->slave, method);
    if (fn) {
        if (fmt) {
            va_start(ap, fmt);
            args = Py_VaBuildValue(fmt, ap);
            va_end(ap);
        } else {
            args = PyTuple_New(0);
        }
        if (args) res = PyObject_CallObject(fn, args);
        Py_XDECREF(args);
        Py_DECREF(fn);
    }
    s = finish(c, res, where);
    PyGILState_Release(g);
    return s;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component p, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Comp *c = comp_of(p);
    PyGILState_STATE g;
    PyObject *stop, *tol, *fn, *res = NULL;
    fmi2Status s;
    if (!c) return fmi2Error;
    g = PyGILState_Ensure();
    stop = stopTimeDefined ? PyFloat_FromDouble(stopTime) : (Py_INCREF(Py_None), Py_None);
    tol = toleranceDefined ? PyFloat_FromDouble(tolerance) : (Py_INCREF(Py_None), Py_None);
    fn = PyObject_GetAttrString(c->slave, "setup_experiment");
    if (fn && stop && tol) res = PyObject_CallFunction(fn, "dOO", startTime, stop, tol);
    Py_XDECREF(fn); Py_XDECREF(stop); Py_XDECREF(tol);
    s = finish(c, res, "fmi2SetupExperiment");
    if (s <= fmi2Warning) c->last_time = startTime;
    PyGILState_Release(g);
    return s;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component p)
{
    return call_method(p, "enter_initialization_mode", "fmi2EnterInitializationMode", NULL);
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component p)
{
    return call_method(p, "exit_initialization_mode", "fmi2ExitInitializationMode", NULL);
}

EXPORT fmi2Status fmi2Terminate(fmi2Component p)
{
    return call_method(p, "terminate", "fmi2Terminate", NULL);
}

EXPORT fmi2Status fmi2Reset(fmi2Component p)
{
    Comp *c = comp_of(p);
    PyGILState_STATE g;
    fmi2Status s;
    if (!c) return fmi2Error;
    g = PyGILState_Ensure();
    /* a new instance replaces the old one only once it exists: a failed reset leaves the old one usable */
    s = create_slave(c, "fmi2Reset") == 0 ? fmi2OK : fmi2Error;
    if (s == fmi2OK) { c->last_time = 0.0; c->terminated = 0; c->last_step_status = fmi2OK; }
    PyGILState_Release(g);
    return s;
}

/* ------------------------------------------------------------------ get/set */
static PyObject *vr_list(const fmi2ValueReference vr[], size_t n)
{
    size_t i;
    PyObject *l = PyList_New((Py_ssize_t)n);
    if (!l) return NULL;
    for (i = 0; i < n; i++) {
        PyObject *v = PyLong_FromUnsignedLong(vr[i]);
        if (!v) { Py_DECREF(l); return NULL; }
        PyList_SET_ITEM(l, (Py_ssize_t)i, v);
    }
    return l;
}

enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING };
static const char *const type_name[] = {"Real", "Integer", "Boolean", "String"};
static const char *const getter_name[] = {"get_real", "get_integer", "get_boolean", "get_string"};
static const char *const setter_name[] = {"set_real", "set_integer", "set_boolean", "set_string"};

static fmi2Status get_values(fmi2Component p, const fmi2ValueReference vr[], size_t nvr, void *out, int type)
{
    Comp *c = comp_of(p);
    PyGILState_STATE g;
    PyObject *vrs, *fn, *res = NULL, *seq = NULL;
    fmi2Status s = fmi2OK;
    char where[64];
    size_t i;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    snprintf(where, sizeof where, "fmi2Get%s", type_name[type]);
    if (!vr || !out) { logf_(c, fmi2Error, "%s: NULL array for %zu values", where, nvr); return fmi2Error; }
    g = PyGILState_Ensure();
    vrs = vr_list(vr, nvr);
    fn = type == T_REAL ? (Py_INCREF(c->m_get_real), c->m_get_real) : PyObject_GetAttrString(c->slave, getter_name[type]);
    if (vrs && fn) res = PyObject_CallOneArg(fn, vrs);
    Py_XDECREF(vrs); Py_XDECREF(fn);
    if (!res) { s = status_from_exception(c, where); goto done; }
    seq = PySequence_Fast(res, "the getter did not return a sequence");
    if (!seq) { s = status_from_exception(c, where); goto done; }
    if ((size_t)PySequence_Fast_GET_SIZE(seq) != nvr) {
        logf_(c, fmi2Error, "%s: the slave returned %zd values for %zu value references", where,
              PySequence_Fast_GET_SIZE(seq), nvr);
        s = fmi2Error;
        goto done;
    }
    if (type == T_STRING && PyList_SetSlice(c->strings, 0, PyList_GET_SIZE(c->strings), NULL) != 0) {
        s = status_from_exception(c, where);
        goto done;
    }
    for (i = 0; i < nvr; i++) {
        PyObject *item = PySequence_Fast_GET_ITEM(seq, (Py_ssize_t)i);
        if (type == T_REAL) {
            double v = PyFloat_AsDouble(item);
            if (v == -1.0 && PyErr_Occurred()) { s = status_from_exception(c, where); goto done; }
            ((fmi2Real *)out)[i] = v;
        } else if (type == T_INTEGER) {
            long v = PyLong_AsLong(item);
            if (v == -1 && PyErr_Occurred()) { s = status_from_exception(c, where); goto done; }
            ((fmi2Integer *)out)[i] = (fmi2Integer)v;
        } else if (type == T_BOOLEAN) {
            int v = PyObject_IsTrue(item);
            if (v < 0) { s = status_from_exception(c, where); goto done; }
            ((fmi2Boolean *)out)[i] = v ? fmi2True : fmi2False;
        } else {
            PyObject *keep;
            const char *t = text_of(item, &keep);
            if (!t || PyList_Append(c->strings, keep) != 0) {
                Py_XDECREF(keep);
                if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "a String value is not text");
                s = status_from_exception(c, where);
                goto done;
            }
            Py_DECREF(keep);   /* c->strings holds it until the next fmi2GetString */
            ((fmi2String *)out)[i] = t;
        }
    }
    drain_log(c);
done:
    Py_XDECREF(seq);
    Py_XDECREF(res);
    PyGILState_Release(g);
    return s;
}

static fmi2Status set_values(fmi2Component p, const fmi2ValueReference vr[], size_t nvr, const void *in, int type)
{
    Comp *c = comp_of(p);
    PyGILState_STATE g;
    PyObject *vrs, *vals, *fn, *res = NULL;
    fmi2Status s;
    char where[64];
    size_t i;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    snprintf(where, sizeof where, "fmi2Set%s", type_name[type]);
    if (!vr || !in) { logf_(c, fmi2Error, "%s: NULL array for %zu values", where, nvr); return fmi2Error; }
    g = PyGILState_Ensure();
    vrs = vr_list(vr, nvr);
    vals = PyList_New((Py_ssize_t)nvr);
    for (i = 0; vals && i < nvr; i++) {
        PyObject *v;
        if (type == T_REAL) v = PyFloat_FromDouble(((const fmi2Real *)in)[i]);
        else if (type == T_INTEGER) v = PyLong_FromLong(((const fmi2Integer *)in)[i]);
        else if (type == T_BOOLEAN) v = PyBool_FromLong(((const fmi2Boolean *)in)[i]);
        else {
            const char *t = ((const fmi2String *)in)[i];
            v = t ? PyUnicode_DecodeUTF8(t, (Py_ssize_t)strlen(t), "replace") : (Py_INCREF(Py_None), Py_None);
        }
        if (!v) { Py_CLEAR(vals); break; }
        PyList_SET_ITEM(vals, (Py_ssize_t)i, v);
    }
    fn = type == T_REAL ? (Py_INCREF(c->m_set_real), c->m_set_real) : PyObject_GetAttrString(c->slave, setter_name[type]);
    if (vrs && vals && fn) res = PyObject_CallFunctionObjArgs(fn, vrs, vals, NULL);
    Py_XDECREF(vrs); Py_XDECREF(vals); Py_XDECREF(fn);
    s = finish(c, res, where);
    PyGILState_Release(g);
    return s;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{ return get_values(c, vr, nvr, value, T_REAL); }
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{ return get_values(c, vr, nvr, value, T_INTEGER); }
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ return get_values(c, vr, nvr, value, T_BOOLEAN); }
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ return get_values(c, vr, nvr, (void *)value, T_STRING); }
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{ return set_values(c, vr, nvr, value, T_REAL); }
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ return set_values(c, vr, nvr, value, T_INTEGER); }
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ return set_values(c, vr, nvr, value, T_BOOLEAN); }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{ return set_values(c, vr, nvr, (const void *)value, T_STRING); }

/* ------------------------------------------------------------------ FMU state */
static State *state_of(fmi2FMUstate s)
{
    State *st = (State *)s;
    return (st && st->magic == STATE_MAGIC && st->obj) ? st : NULL;
}

static void free_state_record(State *st)
{
    Py_CLEAR(st->obj);
    Py_CLEAR(st->bytes);
    st->magic = 0;
    free(st);
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component p, fmi2FMUstate *FMUstate)
{
    Comp *c = comp_of(p);
    PyGILState_STATE g;
    PyObject *obj;
    State *st;
    fmi2Status s = fmi2OK;
    if (!c) return fmi2Error;
    if (!FMUstate) { logf_(c, fmi2Error, "fmi2GetFMUstate: FMUstate is NULL"); return fmi2Error; }
    g = PyGILState_Ensure();
    obj = PyObject_CallMethod(c->slave, "_get_fmu_state", NULL);
    if (!obj) { s = status_from_exception(c, "fmi2GetFMUstate"); goto done; }
    st = state_of(*FMUstate);
    if (st) {                              /* overwrite the state the master passed in */
        Py_SETREF(st->obj, obj);
        Py_CLEAR(st->bytes);
    } else {
        st = (State *)calloc(1, sizeof(State));
        if (!st) { Py_DECREF(obj); logf_(c, fmi2Error, "fmi2GetFMUstate: out of memory"); s = fmi2Error; goto done; }
        st->magic = STATE_MAGIC;
        st->obj = obj;
        *FMUstate = st;
    }
    drain_log(c);
done:
    PyGILState_Release(g);
    return s;
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component p, fmi2FMUstate FMUstate)
{
    Comp *c = comp_of(p);
    State *st = state_of(FMUstate);
    PyGILState_STATE g;
    PyObject *res;
    fmi2Status s;
    if (!c) return fmi2Error;
    if (!st) { logf_(c, fmi2Error, "fmi2SetFMUstate: not an FMU state of this FMU (NULL or freed)"); return fmi2Error; }
    g = PyGILState_Ensure();
    res = PyObject_CallMethod(c->slave, "_set_fmu_state", "(O)", st->obj);
    s = finish(c, res, "fmi2SetFMUstate");
    PyGILState_Release(g);
    return s;
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component p, fmi2FMUstate *FMUstate)
{
    Comp *c = comp_of(p);
    State *st;
    PyGILState_STATE g;
    if (!c) return fmi2Error;
    if (!FMUstate || !*FMUstate) return fmi2OK;
    st = state_of(*FMUstate);
    if (!st) { logf_(c, fmi2Error, "fmi2FreeFMUstate: not an FMU state of this FMU"); return fmi2Error; }
    g = PyGILState_Ensure();
    free_state_record(st);
    PyGILState_Release(g);
    *FMUstate = NULL;
    return fmi2OK;
}

/* st->bytes = slave._fmu_state_to_bytes(st->obj), once. */
static fmi2Status state_bytes(Comp *c, State *st, const char *where)
{
    PyObject *b;
    if (st->bytes) return fmi2OK;
    b = PyObject_CallMethod(c->slave, "_fmu_state_to_bytes", "(O)", st->obj);
    if (!b) return status_from_exception(c, where);
    if (!PyBytes_Check(b)) {
        Py_DECREF(b);
        logf_(c, fmi2Error, "%s: the slave's serialization is not bytes", where);
        return fmi2Error;
    }
    st->bytes = b;
    drain_log(c);
    return fmi2OK;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component p, fmi2FMUstate FMUstate, size_t *size)
{
    Comp *c = comp_of(p);
    State *st = state_of(FMUstate);
    PyGILState_STATE g;
    fmi2Status s;
    if (!c) return fmi2Error;
    if (!st || !size) { logf_(c, fmi2Error, "fmi2SerializedFMUstateSize: invalid FMU state or size pointer"); return fmi2Error; }
    g = PyGILState_Ensure();
    s = state_bytes(c, st, "fmi2SerializedFMUstateSize");
    if (s <= fmi2Warning) *size = (size_t)PyBytes_GET_SIZE(st->bytes);
    PyGILState_Release(g);
    return s;
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component p, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    Comp *c = comp_of(p);
    State *st = state_of(FMUstate);
    PyGILState_STATE g;
    fmi2Status s;
    if (!c) return fmi2Error;
    if (!st || (!serializedState && size)) { logf_(c, fmi2Error, "fmi2SerializeFMUstate: invalid FMU state or buffer"); return fmi2Error; }
    g = PyGILState_Ensure();
    s = state_bytes(c, st, "fmi2SerializeFMUstate");
    if (s <= fmi2Warning) {
        size_t n = (size_t)PyBytes_GET_SIZE(st->bytes);
        if (size < n) {
            logf_(c, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes, the state needs %zu "
                  "(fmi2SerializedFMUstateSize)", size, n);
            s = fmi2Error;
        } else {
            memcpy(serializedState, PyBytes_AS_STRING(st->bytes), n);
        }
    }
    PyGILState_Release(g);
    return s;
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component p, const fmi2Byte serializedState[], size_t size,
                                          fmi2FMUstate *FMUstate)
{
    Comp *c = comp_of(p);
    PyGILState_STATE g;
    PyObject *b, *obj = NULL;
    fmi2Status s = fmi2OK;
    if (!c) return fmi2Error;
    if (!FMUstate || (!serializedState && size)) {
        logf_(c, fmi2Error, "fmi2DeSerializeFMUstate: NULL buffer or FMUstate pointer");
        return fmi2Error;
    }
    g = PyGILState_Ensure();
    b = PyBytes_FromStringAndSize(serializedState ? serializedState : "", (Py_ssize_t)size);
    if (b) obj = PyObject_CallMethod(c->slave, "_fmu_state_from_bytes", "(O)", b);
    Py_XDECREF(b);
    if (!obj) { s = status_from_exception(c, "fmi2DeSerializeFMUstate"); goto done; }
    {
        State *st = state_of(*FMUstate);
        if (st) {
            Py_SETREF(st->obj, obj);
            Py_CLEAR(st->bytes);
        } else {
            st = (State *)calloc(1, sizeof(State));
            if (!st) { Py_DECREF(obj); s = fmi2Error; goto done; }
            st->magic = STATE_MAGIC;
            st->obj = obj;
            *FMUstate = st;
        }
    }
    drain_log(c);
done:
    PyGILState_Release(g);
    return s;
}

/* ------------------------------------------------------------------ stepping */
EXPORT fmi2Status fmi2DoStep(fmi2Component p, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Comp *c = comp_of(p);
    PyGILState_STATE g;
    PyObject *t, *h, *res = NULL;
    fmi2Status s;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    g = PyGILState_Ensure();
    t = PyFloat_FromDouble(currentCommunicationPoint);
    h = PyFloat_FromDouble(communicationStepSize);
    if (t && h) res = PyObject_CallFunctionObjArgs(c->m_do_step, t, h, NULL);
    Py_XDECREF(t); Py_XDECREF(h);
    s = finish(c, res, "fmi2DoStep");
    c->last_step_status = s;
    if (s <= fmi2Warning) c->last_time = currentCommunicationPoint + communicationStepSize;
    PyGILState_Release(g);
    return s;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component p)
{
    Comp *c = comp_of(p);
    if (!c) return fmi2Error;
    logf_(c, fmi2Error, "fmi2CancelStep: not supported (fmi2DoStep never returns fmi2Pending)");
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component p, const fmi2StatusKind s, fmi2Status *value)
{
    Comp *c = comp_of(p);
    if (!c || !value) return fmi2Error;
    if (s == fmi2DoStepStatus) { *value = (fmi2Status)c->last_step_status; return fmi2OK; }
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component p, const fmi2StatusKind s, fmi2Real *value)
{
    Comp *c = comp_of(p);
    if (!c || !value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) { *value = c->last_time; return fmi2OK; }
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component p, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return comp_of(p) ? fmi2Discard : fmi2Error;
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component p, const fmi2StatusKind s, fmi2Boolean *value)
{
    Comp *c = comp_of(p);
    if (!c || !value) return fmi2Error;
    if (s == fmi2Terminated) { *value = c->terminated ? fmi2True : fmi2False; return fmi2OK; }
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component p, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return comp_of(p) ? fmi2Discard : fmi2Error;
}

static fmi2Status unsupported(fmi2Component p, const char *what)
{
    Comp *c = comp_of(p);
    if (!c) return fmi2Error;
    logf_(c, fmi2Error, "%s: not supported by this FMU (its modelDescription does not claim it)", what);
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                               const fmi2ValueReference vKnown[], size_t nKnown,
                                               const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                              const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives (give the derivatives as the _dot/_ddot inputs)");
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
