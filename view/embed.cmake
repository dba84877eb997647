# embed.cmake: -DIN=page.html -DOUT=view_page.c — the page as a C byte array (cls_view_page,
# cls_view_page_size), so that `cls view` needs no file beside it (CMakeLists.txt, view/).
file(READ "${IN}" hex HEX)
string(LENGTH "${hex}" n)
math(EXPR size "${n} / 2")
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," body "${hex}")
string(REGEX REPLACE "((0x[0-9a-f][0-9a-f],){32})" "\\1\n" body "${body}")
file(WRITE "${OUT}" "/* generated from view/page.html by view/embed.cmake — do not edit */\n#include <stddef.h>\n"
     "const unsigned char cls_view_page[] = {\n${body}0x00};\nconst size_t cls_view_page_size = ${size};\n")
