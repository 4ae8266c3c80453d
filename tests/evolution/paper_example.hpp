// The 17-instruction example genome of the paper's section 3.5, in both of its forms.
#pragma once

namespace regait::evolution::testing {

inline constexpr const char* kPaperGenomeText =
    "8, 22, 3, 12,\n"
    "19, 11, 2, 16,\n"
    "15, 12, 3, 12,\n"
    "8, 3, 4, 19,\n"
    "12, 12, 4, 21,\n"
    "1, 6, 5, 12,\n"
    "20, 3, 1, 19,\n"
    "9, 12, 2, 21,\n"
    "23, 5, 3, 19,\n"
    "16, 9, 3, 14,\n"
    "13, 21, 5, 19,\n"
    "6, 13, 5, 14,\n"
    "16, 22, 3, 16,\n"
    "16, 3, 4, 18,\n"
    "8, 19, 2, 13,\n"
    "20, 5, 3, 20,\n"
    "13, 6, 1, 14,\n";

// The listing exactly as printed in the paper. Its line 3 is an erratum: instruction 3
// is "15, 12, 3, 12," with op 3 = MUL (Table 1; instruction 1 has the same op and is
// printed with '*'), yet it is printed "Reg12 = Reg15 / Reg12;".
inline constexpr const char* kPaperPrintedListing =
    "Reg12 = Reg8 * Reg22;\n"
    "Reg16 = Reg19 - Reg11;\n"
    "Reg12 = Reg15 / Reg12;\n"
    "Reg19 = Reg8 / Reg3;\n"
    "Reg21 = Reg12 / Reg12;\n"
    "Reg12 = sin(Reg1);\n"
    "Reg19 = Reg20 + Reg3;\n"
    "Reg21 = Reg9 - Reg12;\n"
    "Reg19 = Reg23 * Reg5;\n"
    "Reg14 = Reg16 * Reg9;\n"
    "Reg19 = sin(Reg13);\n"
    "Reg14 = sin(Reg6);\n"
    "Reg16 = Reg16 * Reg22;\n"
    "Reg18 = Reg16 / Reg3;\n"
    "Reg13 = Reg8 - Reg19;\n"
    "Reg20 = Reg20 * Reg5;\n"
    "Reg14 = Reg13 + Reg6;\n";

// The paper's listing with the erratum of line 3 corrected to MUL: what to_listing gives.
inline constexpr const char* kPaperGenomeListing =
    "Reg12 = Reg8 * Reg22;\n"
    "Reg16 = Reg19 - Reg11;\n"
    "Reg12 = Reg15 * Reg12;\n"
    "Reg19 = Reg8 / Reg3;\n"
    "Reg21 = Reg12 / Reg12;\n"
    "Reg12 = sin(Reg1);\n"
    "Reg19 = Reg20 + Reg3;\n"
    "Reg21 = Reg9 - Reg12;\n"
    "Reg19 = Reg23 * Reg5;\n"
    "Reg14 = Reg16 * Reg9;\n"
    "Reg19 = sin(Reg13);\n"
    "Reg14 = sin(Reg6);\n"
    "Reg16 = Reg16 * Reg22;\n"
    "Reg18 = Reg16 / Reg3;\n"
    "Reg13 = Reg8 - Reg19;\n"
    "Reg20 = Reg20 * Reg5;\n"
    "Reg14 = Reg13 + Reg6;\n";

// sha256sum of kPaperGenomeText, computed outside regait.
inline constexpr const char* kPaperGenomeSha256 =
    "090d74f773c40e671c3e164f8548ebb85fedef4ef43cdb568168b661846e99f7";

}  // namespace regait::evolution::testing
