/* context.c - the Embree device, error messages and version strings. */
#include "context.h"

#include <stdarg.h>
#include <stdbool.h>
#include <sys/types.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void embree_error_callback(void *user, enum RTCError code, const char *message)
{
    pvacc_context *context = user;
    snprintf(context->embree_error, sizeof context->embree_error, "Embree error %d: %s", (int)code,
             message ? message : "");
}

static bool embree_memory_monitor(void *user, ssize_t bytes, bool post)
{
    pvacc_context *context = user;
    atomic_fetch_add(&context->embree_bytes, (long long)bytes);
    return true;
}

pvacc_status pv_fail(pvacc_context *context, pvacc_status status, const char *format, ...)
{
    if (!context) return status;
    va_list args;
    va_start(args, format);
    pthread_mutex_lock(&context->error_lock);
    vsnprintf(context->last_error, sizeof context->last_error, format, args);
    pthread_mutex_unlock(&context->error_lock);
    va_end(args);
    return status;
}

pvacc_status pvacc_context_create(pvacc_context **out_context)
{
    if (!out_context) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_context = NULL;
    pvacc_context *context = calloc(1, sizeof *context);
    if (!context) return PVACC_ERROR_OUT_OF_MEMORY;
    pthread_mutex_init(&context->error_lock, NULL);
    /* Our own threads do the work; Embree's TBB threads are only used to build. */
    context->device = rtcNewDevice("verbose=0");
    if (!context->device) {
        pthread_mutex_destroy(&context->error_lock);
        free(context);
        return PVACC_ERROR_EMBREE;
    }
    /* The Embree that answers must be the one we were compiled against: in a
     * process that already holds another Embree (Blender links Embree 4),
     * rtc* calls bound to the wrong copy would corrupt memory, not fail. */
    ssize_t version = rtcGetDeviceProperty(context->device, RTC_DEVICE_PROPERTY_VERSION);
    if (version / 10000 != RTC_VERSION / 10000) { /* one ABI per major version (soname) */
        rtcReleaseDevice(context->device);
        pthread_mutex_destroy(&context->error_lock);
        free(context);
        return PVACC_ERROR_EMBREE;
    }
    snprintf(context->embree_version, sizeof context->embree_version, "%d.%d.%d", (int)(version / 10000),
             (int)(version / 100 % 100), (int)(version % 100));
    rtcSetDeviceErrorFunction(context->device, embree_error_callback, context);
    rtcSetDeviceMemoryMonitorFunction(context->device, embree_memory_monitor, context);
    *out_context = context;
    return PVACC_OK;
}

void pvacc_context_destroy(pvacc_context *context)
{
    if (!context) return;
    /* Embree keeps the device while scenes hold it: a scene released after its
     * context (a garbage collector's order at exit) must not call back into
     * freed memory. */
    rtcSetDeviceErrorFunction(context->device, NULL, NULL);
    rtcSetDeviceMemoryMonitorFunction(context->device, NULL, NULL);
    rtcReleaseDevice(context->device);
    pthread_mutex_destroy(&context->error_lock);
    free(context);
}

const char *pvacc_context_embree_version(const pvacc_context *context)
{
    return context ? context->embree_version : "";
}

const char *pvacc_context_last_error(const pvacc_context *context)
{
    return context ? context->last_error : "no context";
}

const char *pvacc_status_string(pvacc_status status)
{
    switch (status) {
    case PVACC_OK: return "ok";
    case PVACC_ERROR_INVALID_ARGUMENT: return "invalid argument";
    case PVACC_ERROR_OUT_OF_MEMORY: return "out of memory";
    case PVACC_ERROR_EMBREE: return "Embree error";
    case PVACC_ERROR_INVALID_STATE: return "invalid state";
    case PVACC_ERROR_CANCELLED: return "cancelled";
    case PVACC_ERROR_THREAD: return "thread error";
    }
    return "unknown status";
}

#define PV_STR2(x) #x
#define PV_STR(x) PV_STR2(x)

const char *pvacc_version_string(void)
{
    return PV_STR(PVACC_VERSION_MAJOR) "." PV_STR(PVACC_VERSION_MINOR) "." PV_STR(
        PVACC_VERSION_PATCH) " (Embree " RTC_VERSION_STRING ")";
}
