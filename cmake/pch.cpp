// The translation unit that tilf_executable_pch's precompiled header is built with.
