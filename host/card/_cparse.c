/* Compiled passes of the card reader (host.card._lines and host.card._fast).
 *
 * Two functions over the card's bytes (any object with the buffer protocol),
 * writing into arrays the caller allocated (numpy arrays, through the buffer
 * protocol: this file needs only the CPython headers). Each releases the GIL
 * while it runs.
 *
 *   scan(data, begin, soft_end, starts, body_end, kind, line0, max_sample_len)
 *       -> (next_begin, nlines, last_has_nl, full)
 *       splits the lines that start in [begin, soft_end) (each up to its LF, or
 *       the end of the data), and for line number line0 + k writes its first
 *       byte, where its "*HH" tail begins (its end when it has none) and its kind
 *       (the K_* codes of host.card._lines), checking the line's XOR checksum.
 *       The rules are those of host.card._lines._classify, byte for byte. Stops
 *       early, with full = True, when the arrays have no room for another line
 *       (the caller grows them and goes on from next_begin).
 *
 *   parse(data, starts, body_end, idx, ncol, outs, bad) -> n_bad
 *       for every sample line idx[k]: checks its "*HH" tail and XOR checksum and
 *       reads its body as exactly ncol numbers -?[0-9]{1,18} separated by commas,
 *       into outs[j][k] (int64 outputs as read; int32 outputs clamped to the
 *       int32 range), in one pass over its bytes. Any other line (another count,
 *       any other byte, an empty or 19+ digit number, a checksum that does not
 *       match) gets bad[k] = True and undefined outputs: the reader hands it to
 *       its careful per-line path, which says what is wrong.
 *
 * Card format: docs/card-format.md (a line is BODY*HH, HH the XOR of the body's
 * bytes as two upper-case hex digits; LF or CRLF line ends).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdint.h>
#include <string.h>

enum { K_BLANK, K_DAMAGED, K_HEADER, K_EVENT, K_SAMPLE, K_OTHER, K_UNWRITTEN };

/* the value of an upper-case hex digit, -1 for any other byte */
static int hex_value(unsigned char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* ------------------------------------------------------------ integer arrays */

/* A C-contiguous one-dimensional array of signed integers of 4 or 8 bytes. */
typedef struct {
    Py_buffer view;
    char *ptr;
    Py_ssize_t n;
    int size; /* bytes per item: 4 or 8 */
    int held;
} IntArray;

static int int_array(PyObject *obj, int writable, const char *what, IntArray *a) {
    int flags = PyBUF_FORMAT | PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0);
    a->held = 0;
    if (PyObject_GetBuffer(obj, &a->view, flags) < 0) return -1;
    a->held = 1;
    const char *f = a->view.format ? a->view.format : "B";
    while (*f == '@' || *f == '=' || *f == '<') f++;
    int ok = a->view.ndim == 1 && f[0] != '\0' && f[1] == '\0' &&
             ((a->view.itemsize == 4 && (f[0] == 'i' || (f[0] == 'l' && sizeof(long) == 4))) ||
              (a->view.itemsize == 8 && (f[0] == 'q' || (f[0] == 'l' && sizeof(long) == 8))));
    if (!ok) {
        PyErr_Format(PyExc_TypeError, "%s: a 1-d contiguous int32 or int64 array is needed",
                     what);
        return -1;
    }
    a->ptr = (char *)a->view.buf;
    a->n = a->view.shape ? a->view.shape[0] : a->view.len / a->view.itemsize;
    a->size = (int)a->view.itemsize;
    return 0;
}

static void int_array_release(IntArray *a) {
    if (a->held) PyBuffer_Release(&a->view);
    a->held = 0;
}

static inline int64_t get_int(const IntArray *a, Py_ssize_t i) {
    if (a->size == 4) return ((const int32_t *)a->ptr)[i];
    return ((const int64_t *)a->ptr)[i];
}

static inline void put_int(IntArray *a, Py_ssize_t i, int64_t v) {
    if (a->size == 4)
        ((int32_t *)a->ptr)[i] = (int32_t)v;
    else
        ((int64_t *)a->ptr)[i] = v;
}

/* A C-contiguous buffer of bytes (uint8, int8 or bool). */
static int byte_array(PyObject *obj, int writable, const char *what, Py_buffer *v) {
    int flags = PyBUF_FORMAT | PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, v, flags) < 0) return -1;
    if (v->itemsize != 1) {
        PyBuffer_Release(v);
        PyErr_Format(PyExc_TypeError, "%s: a contiguous array of bytes is needed", what);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------ scan */

/* XOR of the bytes p[0:n], eight at a time */
static unsigned int xor_bytes(const unsigned char *p, Py_ssize_t n) {
    uint64_t w = 0;
    Py_ssize_t k = 0;
    for (; k + 8 <= n; k += 8) {
        uint64_t x;
        memcpy(&x, p + k, 8);
        w ^= x;
    }
    w ^= w >> 32;
    w ^= w >> 16;
    w ^= w >> 8;
    unsigned int x = (unsigned int)(w & 0xFF);
    for (; k < n; k++) x ^= p[k];
    return x;
}

/* Kind and body end of the line [st, en) (LF cut off), as host.card._lines._classify. */
static int classify(const unsigned char *d, Py_ssize_t st, Py_ssize_t en,
                    Py_ssize_t max_sample_len, Py_ssize_t *body_end) {
    if (en > st && d[en - 1] == '\r') en--;
    Py_ssize_t length = en - st;
    int tail_ok = 0, h1 = -1, h2 = -1;
    if (length >= 4 && d[en - 3] == '*') {
        h1 = hex_value(d[en - 2]);
        h2 = hex_value(d[en - 1]);
        tail_ok = h1 >= 0 && h2 >= 0;
    }
    Py_ssize_t be = tail_ok ? en - 3 : en;
    *body_end = be;
    if (length > 0 && (memchr(d + st, 0, (size_t)length) || memchr(d + st, 0xFF, (size_t)length)))
        return K_UNWRITTEN;
    if (length == 0) return K_BLANK;
    if (!tail_ok || be <= st) return K_DAMAGED;
    unsigned int x = xor_bytes(d + st, be - st);
    if ((int)x != h1 * 16 + h2) return K_DAMAGED;
    unsigned char first = d[st];
    if (first == '#') return K_HEADER;
    if (first == '!') return K_EVENT;
    if (first >= '0' && first <= '9' && length <= max_sample_len) return K_SAMPLE;
    return K_OTHER;
}

static PyObject *scan(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *data_obj, *starts_obj, *ends_obj, *kind_obj;
    Py_ssize_t begin, soft_end, line0, max_sample_len;
    if (!PyArg_ParseTuple(args, "OnnOOOnn:scan", &data_obj, &begin, &soft_end, &starts_obj,
                          &ends_obj, &kind_obj, &line0, &max_sample_len))
        return NULL;
    Py_buffer d, kind;
    IntArray starts, ends;
    starts.held = ends.held = 0;
    if (byte_array(data_obj, 0, "data", &d) < 0) return NULL;
    if (byte_array(kind_obj, 1, "kind", &kind) < 0) {
        PyBuffer_Release(&d);
        return NULL;
    }
    PyObject *result = NULL;
    if (int_array(starts_obj, 1, "starts", &starts) < 0 ||
        int_array(ends_obj, 1, "body_end", &ends) < 0)
        goto done;
    if (starts.n != ends.n || starts.n != kind.len) {
        PyErr_SetString(PyExc_ValueError, "starts, body_end and kind differ in length");
        goto done;
    }
    if (begin < 0 || begin > d.len || line0 < 0 || line0 > starts.n) {
        PyErr_SetString(PyExc_ValueError, "begin or line0 out of range");
        goto done;
    }
    if (starts.size == 4 && d.len > INT32_MAX) {
        PyErr_SetString(PyExc_ValueError, "int32 line offsets for data of 2 GB or more");
        goto done;
    }
    Py_ssize_t size = d.len, pos = begin, line = line0;
    int last_has_nl = 1, full = 0;
    Py_BEGIN_ALLOW_THREADS
    const unsigned char *bytes = (const unsigned char *)d.buf;
    unsigned char *kinds = (unsigned char *)kind.buf;
    while (pos < size && pos < soft_end) {
        if (line >= starts.n) {
            full = 1;
            break;
        }
        const unsigned char *q = memchr(bytes + pos, '\n', (size_t)(size - pos));
        Py_ssize_t en = q ? (Py_ssize_t)(q - bytes) : size;
        Py_ssize_t be;
        kinds[line] = (unsigned char)classify(bytes, pos, en, max_sample_len, &be);
        put_int(&starts, line, pos);
        put_int(&ends, line, be);
        line++;
        if (!q) {
            last_has_nl = 0;
            pos = size;
        } else {
            pos = en + 1;
        }
    }
    Py_END_ALLOW_THREADS
    result = Py_BuildValue("nnOO", pos, line - line0, last_has_nl ? Py_True : Py_False,
                           full ? Py_True : Py_False);
done:
    int_array_release(&starts);
    int_array_release(&ends);
    PyBuffer_Release(&kind);
    PyBuffer_Release(&d);
    return result;
}

/* ------------------------------------------------------------ parse */

static inline void store(IntArray *o, Py_ssize_t k, int64_t v) {
    if (o->size == 4) {
        if (v > INT32_MAX) v = INT32_MAX;
        if (v < INT32_MIN) v = INT32_MIN;
        ((int32_t *)o->ptr)[k] = (int32_t)v;
    } else {
        ((int64_t *)o->ptr)[k] = v;
    }
}

#define ONES UINT64_C(0x0101010101010101)

/* the 8-byte words below are read with the first byte lowest: little-endian only */
static int little_endian(void) {
    const uint16_t one = 1;
    unsigned char first;
    memcpy(&first, &one, 1);
    return first == 1;
}

/* index of the lowest byte of w (not 0) that has its top bit set */
static inline int first_marked_byte(uint64_t w) {
#if defined(__GNUC__) || defined(__clang__)
    return __builtin_ctzll(w) >> 3;
#else
    int i = 0;
    while (!(w & 0x80)) {
        w >>= 8;
        i++;
    }
    return i;
#endif
}

/* Reads the body [s, e) with its tail at e: 1 if its checksum matches and it is ncol
 * numbers -?[0-9]{1,18}, writing column j to outs[j][k]; 0 otherwise.
 * A number of at most 7 digits whose end lies in the 8 bytes from its first digit is
 * read from one little-endian word (the first character in the lowest byte): the
 * digits are found by a bytewise compare, moved to the top of the word and combined
 * in three multiply-shift steps (pairs, fours, eights); longer numbers and numbers
 * near the end of the data (and every number on a big-endian machine) digit by digit. */
static int parse_line(const unsigned char *d, Py_ssize_t size, Py_ssize_t s, Py_ssize_t e,
                      Py_ssize_t ncol, IntArray *outs, Py_ssize_t k, int words) {
    if (s < 0 || e <= s || e + 3 > size || d[e] != '*') return 0;
    int h1 = hex_value(d[e + 1]), h2 = hex_value(d[e + 2]);
    if (h1 < 0 || h2 < 0) return 0;
    if ((int)xor_bytes(d + s, e - s) != h1 * 16 + h2) return 0;
    Py_ssize_t p = s, col = 0;
    for (;;) {
        if (col == ncol) return 0;
        int neg = d[p] == '-';
        p += neg;
        int64_t v = 0;
        int nd = 8;
        if (words && p + 8 <= size) {
            uint64_t w;
            memcpy(&w, d + p, 8);
            uint64_t x = w ^ (ONES * 0x30);             /* a digit byte is now 0..9 */
            /* the top bit of each byte that is not 0..9 */
            uint64_t other = (((x & (ONES * 0x7F)) + ONES * 0x76) | x) & (ONES * 0x80);
            if (other) {
                nd = first_marked_byte(other);          /* digits before the first other */
                if (nd == 0) return 0;                  /* an empty number, or '-' alone */
                x <<= 8 * (8 - nd);                     /* the digits at the top, zeros below */
                x = x * 10 + (x >> 8);
                x = (((x & UINT64_C(0x000000FF000000FF)) * (100 + (UINT64_C(1000000) << 32))) +
                     (((x >> 16) & UINT64_C(0x000000FF000000FF)) *
                      (1 + (UINT64_C(10000) << 32)))) >> 32;
                v = (int64_t)x;
                p += nd;
            }
        }
        if (nd == 8) {                                  /* long, or near the end */
            Py_ssize_t q = p;
            while (p < e) {
                unsigned int dig = (unsigned int)d[p] - '0';
                if (dig > 9) break;
                if (p - q == 18) return 0;              /* a 19th digit */
                v = v * 10 + (int64_t)dig;
                p++;
            }
            if (p == q) return 0;
        }
        store(&outs[col], k, neg ? -v : v);
        col++;
        if (p == e) break;
        if (d[p] != ',') return 0;
        p++;
    }
    return col == ncol;
}

static PyObject *parse(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *data_obj, *starts_obj, *ends_obj, *idx_obj, *outs_obj, *bad_obj;
    Py_ssize_t ncol;
    if (!PyArg_ParseTuple(args, "OOOOnOO:parse", &data_obj, &starts_obj, &ends_obj, &idx_obj,
                          &ncol, &outs_obj, &bad_obj))
        return NULL;
    if (ncol < 1) {
        PyErr_SetString(PyExc_ValueError, "ncol must be at least 1");
        return NULL;
    }
    PyObject *outs_seq = PySequence_Fast(outs_obj, "outs must be a sequence of arrays");
    if (!outs_seq) return NULL;
    if (PySequence_Fast_GET_SIZE(outs_seq) != ncol) {
        Py_DECREF(outs_seq);
        PyErr_SetString(PyExc_ValueError, "outs must hold ncol arrays");
        return NULL;
    }
    IntArray *outs = PyMem_Calloc((size_t)ncol, sizeof(IntArray));
    if (!outs) {
        Py_DECREF(outs_seq);
        return PyErr_NoMemory();
    }
    Py_buffer d, bad;
    int have_d = 0, have_bad = 0;
    IntArray starts, ends, idx;
    starts.held = ends.held = idx.held = 0;
    PyObject *result = NULL;
    if (byte_array(data_obj, 0, "data", &d) < 0) goto done;
    have_d = 1;
    if (byte_array(bad_obj, 1, "bad", &bad) < 0) goto done;
    have_bad = 1;
    if (int_array(starts_obj, 0, "starts", &starts) < 0 ||
        int_array(ends_obj, 0, "body_end", &ends) < 0 || int_array(idx_obj, 0, "idx", &idx) < 0)
        goto done;
    Py_ssize_t n = idx.n;
    for (Py_ssize_t j = 0; j < ncol; j++) {
        if (int_array(PySequence_Fast_GET_ITEM(outs_seq, j), 1, "outs", &outs[j]) < 0) goto done;
        if (outs[j].n != n) {
            PyErr_SetString(PyExc_ValueError, "every output must have one item per line");
            goto done;
        }
    }
    if (bad.len != n || starts.n != ends.n) {
        PyErr_SetString(PyExc_ValueError, "bad, starts or body_end has the wrong length");
        goto done;
    }
    Py_ssize_t nbad = 0, out_of_range = 0;
    int words = little_endian();
    Py_BEGIN_ALLOW_THREADS
    const unsigned char *bytes = (const unsigned char *)d.buf;
    char *flags = (char *)bad.buf;
    for (Py_ssize_t k = 0; k < n; k++) {
        int64_t i = get_int(&idx, k);
        if (i < 0 || i >= starts.n) {
            out_of_range = 1;
            break;
        }
        int ok = parse_line(bytes, d.len, (Py_ssize_t)get_int(&starts, (Py_ssize_t)i),
                            (Py_ssize_t)get_int(&ends, (Py_ssize_t)i), ncol, outs, k, words);
        flags[k] = (char)!ok;
        nbad += !ok;
    }
    Py_END_ALLOW_THREADS
    if (out_of_range) {
        PyErr_SetString(PyExc_IndexError, "idx: a line index outside the line table");
        goto done;
    }
    result = PyLong_FromSsize_t(nbad);
done:
    for (Py_ssize_t j = 0; j < ncol; j++) int_array_release(&outs[j]);
    PyMem_Free(outs);
    Py_DECREF(outs_seq);
    int_array_release(&starts);
    int_array_release(&ends);
    int_array_release(&idx);
    if (have_bad) PyBuffer_Release(&bad);
    if (have_d) PyBuffer_Release(&d);
    return result;
}

/* ------------------------------------------------------------ module */

static PyMethodDef methods[] = {
    {"scan", scan, METH_VARARGS,
     "scan(data, begin, soft_end, starts, body_end, kind, line0, max_sample_len) -> "
     "(next_begin, nlines, last_has_nl, full): split and classify the lines starting in "
     "[begin, soft_end)"},
    {"parse", parse, METH_VARARGS,
     "parse(data, starts, body_end, idx, ncol, outs, bad) -> n_bad: checksum and read the "
     "sample lines idx"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_cparse",
    "Compiled line scan and sample parser of the card reader (see _cparse.c).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__cparse(void) { return PyModule_Create(&module); }
