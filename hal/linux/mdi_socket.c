/* mdi_socket.c - the MDI transport over a Unix stream socket. */
#define _GNU_SOURCE
#include "hal/linux/mdi_socket.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

static void drop(hal_mdi *s, int k)
{
    if (s->c[k].fd >= 0) {
        close(s->c[k].fd);
        s->dropped++;
    }
    s->c[k].fd = -1;
    s->c[k].n_in = 0;
    s->c[k].n_out = 0;
    s->c[k].skip = false;
}

static int fill_addr(struct sockaddr_un *a, const char *path)
{
    memset(a, 0, sizeof(*a));
    a->sun_family = AF_UNIX;
    if (strlen(path) >= sizeof(a->sun_path) || strlen(path) >= HAL_MDI_PATH_MAX) {
        return -ENAMETOOLONG;
    }
    strcpy(a->sun_path, path);
    return 0;
}

/* path exists: a socket nobody listens on is stale (removed, returns 0); a live server or any
 * other kind of file is -EADDRINUSE. */
static int clear_stale(const char *path, const struct sockaddr_un *a)
{
    struct stat st;
    if (lstat(path, &st) != 0) {
        return errno == ENOENT ? 0 : -errno;
    }
    if (!S_ISSOCK(st.st_mode)) {
        return -EADDRINUSE;
    }
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        return -errno;
    }
    int live = connect(fd, (const struct sockaddr *)a, sizeof(*a)) == 0;
    close(fd);
    if (live) {
        return -EADDRINUSE;
    }
    return unlink(path) == 0 || errno == ENOENT ? 0 : -errno;
}

int hal_mdi_open(hal_mdi *s, const char *path)
{
    struct sockaddr_un a;
    int rc;

    memset(s, 0, sizeof(*s));
    s->listen_fd = -1;
    for (int k = 0; k < HAL_MDI_MAX_CLIENTS; k++) {
        s->c[k].fd = -1;
    }
    if ((rc = fill_addr(&a, path)) != 0 || (rc = clear_stale(path, &a)) != 0) {
        return rc;
    }
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        return -errno;
    }
    /* Created 0660 from the start: no window where others could connect. */
    mode_t old = umask(0117);
    rc = bind(fd, (const struct sockaddr *)&a, sizeof(a));
    umask(old);
    if (rc != 0) {
        rc = -errno;
        close(fd);
        return rc;
    }
    if (chmod(path, 0660) != 0 || listen(fd, HAL_MDI_MAX_CLIENTS) != 0) {
        rc = -errno;
        close(fd);
        unlink(path);
        return rc;
    }
    s->listen_fd = fd;
    strcpy(s->path, path);
    return 0;
}

static void accept_all(hal_mdi *s)
{
    for (;;) {
        int fd = accept4(s->listen_fd, NULL, NULL, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd < 0) {
            return; /* EAGAIN: none waiting; other errors: retried next poll */
        }
        int k = 0;
        while (k < HAL_MDI_MAX_CLIENTS && s->c[k].fd >= 0) {
            k++;
        }
        if (k == HAL_MDI_MAX_CLIENTS) {
            static const char full[] = "error: too many MDI clients\n";
            (void)!send(fd, full, sizeof(full) - 1, MSG_NOSIGNAL | MSG_DONTWAIT);
            close(fd);
            s->dropped++;
            continue;
        }
        s->c[k].fd = fd;
        s->c[k].n_in = s->c[k].n_out = 0;
        s->c[k].skip = false;
        s->accepted++;
    }
}

static void flush_one(hal_mdi *s, int k)
{
    hal_mdi_client *c = &s->c[k];
    while (c->fd >= 0 && c->n_out > 0) {
        ssize_t w = send(c->fd, c->out, c->n_out, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (w < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
                drop(s, k);
            }
            return;
        }
        memmove(c->out, c->out + w, c->n_out - (size_t)w);
        c->n_out -= (size_t)w;
    }
}

/* The next request buffered by client k, moved to r: a line up to its '\n', or the first
 * OG_MDI_LINE_MAX bytes of an overlong one (whose rest is then skipped). Returns 1 or 0. */
static int take_line(hal_mdi_client *c, int k, hal_mdi_request *r)
{
    for (;;) {
        char *nl = memchr(c->in, '\n', c->n_in);
        if (c->skip) {
            if (nl == NULL) {
                c->n_in = 0;
                return 0;
            }
            c->n_in -= (size_t)(nl + 1 - c->in);
            memmove(c->in, nl + 1, c->n_in);
            c->skip = false;
            continue;
        }
        size_t len = nl != NULL ? (size_t)(nl - c->in) : c->n_in;
        if (nl == NULL && len <= OG_MDI_LINE_MAX) {
            return 0; /* incomplete */
        }
        r->client = k;
        r->overlong = len > OG_MDI_LINE_MAX;
        r->len = r->overlong ? OG_MDI_LINE_MAX : len;
        memcpy(r->text, c->in, r->len);
        r->text[r->len] = '\0';
        if (nl != NULL) {
            c->n_in -= len + 1;
            memmove(c->in, nl + 1, c->n_in);
        } else {
            c->n_in = 0;
            c->skip = true;
        }
        return 1;
    }
}

int hal_mdi_poll(hal_mdi *s, hal_mdi_request *r)
{
    if (s->listen_fd < 0) {
        return -EBADF;
    }
    accept_all(s);
    for (int k = 0; k < HAL_MDI_MAX_CLIENTS; k++) {
        flush_one(s, k);
    }
    for (int k = 0; k < HAL_MDI_MAX_CLIENTS; k++) {
        hal_mdi_client *c = &s->c[k];
        if (c->fd < 0) {
            continue;
        }
        if (take_line(c, k, r)) {
            return 1;
        }
        ssize_t n = recv(c->fd, c->in + c->n_in, sizeof(c->in) - c->n_in, MSG_DONTWAIT);
        if (n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
            drop(s, k);
            continue;
        }
        if (n > 0) {
            c->n_in += (size_t)n;
            if (take_line(c, k, r)) {
                return 1;
            }
        }
    }
    return 0;
}

int hal_mdi_reply(hal_mdi *s, int client, const char *text)
{
    if (client < 0 || client >= HAL_MDI_MAX_CLIENTS || s->c[client].fd < 0) {
        return -ENOTCONN;
    }
    hal_mdi_client *c = &s->c[client];
    size_t len = strlen(text);
    if (c->n_out + len + 1 > sizeof(c->out)) {
        drop(s, client);
        return -ENOBUFS;
    }
    memcpy(c->out + c->n_out, text, len);
    c->out[c->n_out + len] = '\n';
    c->n_out += len + 1;
    flush_one(s, client);
    return 0;
}

int hal_mdi_clients(const hal_mdi *s)
{
    int n = 0;
    for (int k = 0; k < HAL_MDI_MAX_CLIENTS; k++) {
        n += s->c[k].fd >= 0;
    }
    return n;
}

void hal_mdi_flush(hal_mdi *s, int timeout_ms)
{
    struct timespec t0, t;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (;;) {
        bool pending = false;
        for (int k = 0; k < HAL_MDI_MAX_CLIENTS; k++) {
            flush_one(s, k);
            pending = pending || (s->c[k].fd >= 0 && s->c[k].n_out > 0);
        }
        clock_gettime(CLOCK_MONOTONIC, &t);
        long ms = (t.tv_sec - t0.tv_sec) * 1000 + (t.tv_nsec - t0.tv_nsec) / 1000000;
        if (!pending || ms >= timeout_ms) {
            return;
        }
        struct pollfd p[HAL_MDI_MAX_CLIENTS];
        int np = 0;
        for (int k = 0; k < HAL_MDI_MAX_CLIENTS; k++) {
            if (s->c[k].fd >= 0 && s->c[k].n_out > 0) {
                p[np].fd = s->c[k].fd;
                p[np].events = POLLOUT;
                np++;
            }
        }
        (void)poll(p, (nfds_t)np, (int)(timeout_ms - ms));
    }
}

void hal_mdi_close(hal_mdi *s)
{
    for (int k = 0; k < HAL_MDI_MAX_CLIENTS; k++) {
        if (s->c[k].fd >= 0) {
            close(s->c[k].fd);
            s->c[k].fd = -1;
        }
    }
    if (s->listen_fd >= 0) {
        close(s->listen_fd);
        s->listen_fd = -1;
        unlink(s->path);
    }
}
