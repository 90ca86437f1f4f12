/* Test-only stand-in for Windows' bcryptprimitives.dll, built by tests/conformance/wine/run.sh for the Wine runs of
 * the win64 conformance tests and never shipped in an FMU.
 *
 * Rust's standard library (and so HevPlant.dll, HevController.dll and the Windows test binaries) imports
 * ProcessPrng from bcryptprimitives.dll, which every Windows from 10 on has. Debian's Wine 8 has no such DLL, so
 * without this file nothing built by Rust loads under it. It exports that one function, filled from RtlGenRandom
 * (advapi32's SystemFunction036), which Wine does provide. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length)
{
    while (length > 0) {
        ULONG chunk = length > 0x40000000 ? 0x40000000 : (ULONG)length;
        if (!SystemFunction036(data, chunk))
            return FALSE;
        data += chunk;
        length -= chunk;
    }
    return TRUE;
}
