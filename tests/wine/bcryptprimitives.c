/* Test-only stand-in for Windows' bcryptprimitives.dll, which Wine 8 lacks. Rust's std
 * (in the FMU DLLs and in bogie.exe) imports ProcessPrng from it; Windows 10 and newer
 * have it. tests/wine/run.sh builds this into the test Wine prefix only: nothing that
 * is shipped links against it or changes for it. */
#include <windows.h>

/* RtlGenRandom, exported by advapi32 as SystemFunction036. */
BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len)
{
    while (len > 0) {
        ULONG n = len > 0x10000000 ? 0x10000000 : (ULONG)len;
        if (!SystemFunction036(data, n))
            return FALSE;
        data += n;
        len -= n;
    }
    return TRUE;
}
